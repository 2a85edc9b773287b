"""When an episode ends, decided in one place.

Every loop asks :func:`episode_flags`: the compiled step (its ``out.ended``), the Python reference
loop (the same source run as Python), the single env's ``step``, the vector env's compiled gather and,
through the vector env, its SB3 adapter. The rule is the docstrings' ``## Episode End``: terminated by
a protective stop, truncated at the episode's last physics step otherwise.
"""

from __future__ import annotations

from tt_envs.jit import as_python, njit

__all__ = ["episode_flags", "episode_flags_py"]


@njit(inline="always")
def episode_flags(diverged: bool, force_exceeded: bool, k: int, n_physics: int) -> tuple[bool, bool]:
    """``(terminated, truncated)`` after a step that left ``k`` counted physics steps of ``n_physics``,
    with the stop flags ``diverged`` and ``force_exceeded``. At most one is true."""
    terminated = diverged or force_exceeded
    truncated = (not terminated) and k >= n_physics
    return terminated, truncated


#: :func:`episode_flags` for plain Python callers: its Python function (it is only ever inlined into
#: compiled code, so calling the dispatcher would compile it in this process).
episode_flags_py = as_python(episode_flags)
