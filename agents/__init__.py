"""Learned and tuned gains: ``tt-train`` (SB3 PPO/SAC, agents.train), ``tt-tune`` (Optuna CMA-ES/TPE
over constant gains, agents.tune), the trained-policy bundle (agents.policy.load_trained_policy) and
a quick held-out comparison (``python -m agents.heldout``)."""
