"""Learned and tuned gains: ``tt-train`` (SB3 PPO/SAC, agents.train), ``tt-tune`` (Optuna CMA-ES/TPE
over constant gains, agents.tune), the trained-policy bundle (agents.policy.load_trained_policy) and
a quick held-out comparison (``python -m agents.heldout``)."""

import os as _os

# Intel MKL, torch's BLAS on x86, picks its kernels by CPU: an AVX-512 host and an AVX2 host give a
# policy's actions that differ in the last bits, and an episode turns that into costs that differ in
# the 8th digit (measured: the held-out "trained" rows of make eval). One kernel branch for every x86
# CPU with AVX2, strict (the same bits for any thread count), makes a trained policy's results
# reproduce across machines. MKL reads the variable at its first call, so it is set when this package
# is imported, before any policy runs; a user's own MKL_CBWR wins.
_os.environ.setdefault("MKL_CBWR", "AVX2,STRICT")

