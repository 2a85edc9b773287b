"""Start every untrained policy where the env is safe: exactly the zero action, and a small spread.

Every action mode's zero action is safe by construction (the nominal controller, no residual, gravity
compensation alone, the impedance target at the start pose), and ``tests/test_exploration.py`` holds that
per-step Gaussian noise of std ``exp(-2)`` about it finishes at least 9 of 10 nominal episodes.

* **SAC** starts anywhere: its actor's mean and log-std layers get PyTorch's default initialisation, so
  the untrained deterministic action ``tanh(mu)`` lies anywhere in the box (measured on the PUMA's gains
  per step: 20 of 20 held-out episodes ended early), and its ``log_std_init`` is used only with gSDE.
* **PPO** starts near zero (SB3's orthogonal action head, gain 0.01), but not at it: the mean is ~0.01-0.08
  per entry, a constant torque bias that drifts the arm (measured on the planar arm's held-out set: the
  untrained torque policy cost 1366 against the zero action's 1050).

:func:`safe_start` gives both the same start: the mean layer's weights and bias zero (the deterministic
action is exactly 0 until the first update; its gradient, which the hidden features carry, is not), and the
log-std at ``log_std_init`` (SAC: its log-std layer zero-weighted with that bias; PPO: SB3 sets its
parameter so already).

SB3's warm-up (``learning_starts`` steps of uniform actions over the whole box) would undo this;
``agents.config`` makes SAC's ``learning_starts`` 0 unless a config sets it.
"""

from __future__ import annotations

from typing import Any

#: SAC's log-std when the config gives no ``policy_kwargs.log_std_init`` (PPO's default is 0, SB3's SAC
#: gSDE default -3): SB3's ``exp(-2)`` exploration, the std the exploration test uses.
DEFAULT_SAC_LOG_STD = -2.0


def safe_start(model: Any, log_std_init: float | None = None) -> None:
    """Make an untrained SB3 model's deterministic action exactly zero, and (SAC) its std
    ``exp(log_std_init)``; see the module docstring. Models of other kinds are left alone."""
    import torch
    from stable_baselines3 import PPO, SAC

    with torch.no_grad():
        if isinstance(model, PPO):
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()
        elif isinstance(model, SAC):
            actor = model.policy.actor
            actor.mu.weight.zero_()
            actor.mu.bias.zero_()
            if not getattr(actor, "use_sde", False):  # gSDE has its own log-std, set from log_std_init by SB3
                actor.log_std.weight.zero_()
                actor.log_std.bias.fill_(DEFAULT_SAC_LOG_STD if log_std_init is None else float(log_std_init))
