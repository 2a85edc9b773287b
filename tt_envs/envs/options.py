"""The keywords every env shares, declared once: name, default, meaning and check.

A robot's ``__init__`` names only its own keywords and takes the shared ones as ``**options``;
:meth:`TargetTrackEnv._accept_keywords` resolves them into one :class:`SharedOptions` (the robot's
defaults applied, every value checked, unknown keywords refused) and records all keywords for
pickling. Each env's docstring gets the shared rows of its ``## Arguments`` table from here
(:func:`argument_rows`), with that robot's defaults, so the table stays equal to the code (a test
holds it so).

A new shared keyword is one field here (with its ``doc`` and its check: a :class:`Number` declaration,
or a line of :meth:`SharedOptions._check` for a rule a declaration cannot say) and its use. The env keeps
the resolved options (``env.options``); a keyword the compiled step reads also gets its field in
``StepConfig`` (``engine/records.py``), which is filled by name from the env or its options
(``StepBuffers._build_step``), and its use in the step (docs/design.md, *Where a change goes*).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields, replace
from typing import Any

from tt_envs.validation import is_integer

#: ``action_mode`` values: what the action drives (see the robots' Action Space sections).
ACTION_MODES = ("gains", "residual", "torque", "impedance", "impedance_variable")
INNER_LOOPS = ("compiled", "python")
#: Finest physics step (s) and longest episode (physics steps): the per-step episode log is preallocated.
MIN_PHYSICS_DT = 1e-5
MAX_PHYSICS_STEPS = 1_000_000
RENDER_MODES = ("human", "rgb_array")
#: Longest ``obs_history`` (agent steps): a longer memory is a recurrent policy's job.
MAX_OBS_HISTORY = 50


@dataclass(frozen=True)
class Number:
    """A numeric keyword's check, declared with its field: a real number (not a bool or a string), finite,
    ``> 0`` (``>= 0`` with ``zero``), or ``None`` where ``optional``. ``bounded`` says whether some larger
    value is refused elsewhere (a physical or memory bound, e.g. ``desired_force`` by what the motors can
    push): the keyword fuzz test reads it to know whether a huge value must be accepted."""

    zero: bool = False
    optional: bool = False
    bounded: bool = False

    def __call__(self, name: str, value: Any) -> None:
        if value is None and self.optional:
            return
        positive(name, value, allow_zero=self.zero)


def _opt(default: Any, doc: str, shown: str | None = None, check: Number | None = None) -> Any:
    """A field with its docstring-table text (``shown`` overrides how the default is printed) and its
    declared check (run by ``SharedOptions.resolve``)."""
    return field(default=default, metadata={"doc": doc, "shown": shown, "check": check})


@dataclass(frozen=True)
class SharedOptions:
    """Keywords with one meaning on every robot (defaults: the robot may override them)."""

    gains: dict[str, float] | None = _opt(None, "dict overriding nominal gains (names as in ``nominal_gains``)")
    desired_force: float = _opt(10.0, "N along the surface's inward normal", check=Number(bounded=True))
    friction: float = _opt(0.0, "Coulomb coefficient", check=Number(zero=True, bounded=True))
    episode_length: float = _opt(15.0, "s", check=Number(bounded=True))
    physics_dt: float = _opt(0.001, "s", check=Number(bounded=True))
    agent_dt: float = _opt(0.02, "s, a whole multiple of ``physics_dt``; ``episode_length`` (or more) gives one "
                                 "decision per episode", check=Number())
    action_mode: str = _opt("gains", 'also ``"residual"``, ``"torque"``, ``"impedance"``, ``"impedance_variable"`` '
                                     '(see Action Space)')
    gain_decades: float = _opt(1.0, "decades of gain per unit action", check=Number(bounded=True))
    residual_scale: float | None = _opt(None, "N m (N) per unit residual action; ``None``: 0.1 x each motor's "
                                              "torque limit")
    torque_scale: float | None = _opt(None, '``"torque"`` mode: N m (N) per unit action; ``None``: the robot\'s '
                                            "``nominal_torque_scale`` (derived from the nominal controller's torques, "
                                            "see Action Space) with gravity compensation, each motor's torque limit "
                                            "without")
    impedance: dict[str, float] | None = _opt(None, "impedance modes: overrides of ``kp``, ``kp_decades``, "
                                                    "``damping_ratio``, ``linear_speed``, ``angular_speed`` "
                                                    "(``tt_envs.control.impedance.ImpedanceConfig``; see Action "
                                                    "Space)")
    randomize: bool | str | dict[str, Any] = _opt(False, "``True`` (default ranges), a scenario family "
                                                         '(``"stiffness_patches"``, ...; ``tt_envs.families``) or a '
                                                         "dict of ranges (see Randomisation)")
    position_weight: float = _opt(1.0, "reward weight of the position error", check=Number(zero=True))
    force_weight: float = _opt(1.0, "reward weight of the force error", check=Number(zero=True))
    position_scale: float = _opt(0.01, "m (and rad) that count as one unit of position error", check=Number())
    force_scale: float | None = _opt(None, "N that count as one unit of force error; ``None``: ``desired_force``",
                                     check=Number(optional=True))
    divergence_penalty: float | None = _opt(None, "subtracted from the reward of the step on which the simulation "
                                                  "diverged; ``None``: ``worst_cost_rate * episode_length``",
                                            check=Number(zero=True, optional=True))
    force_limit: float | None = _opt(None, "N of contact force that ends the episode; ``None``: 5 x "
                                           "``desired_force``", check=Number(optional=True))
    safety_penalty: float | None = _opt(None, "subtracted from the reward of the step that exceeded ``force_limit``; "
                                              "``None``: ``worst_cost_rate * episode_length``",
                                        check=Number(zero=True, optional=True))
    termination_cost_rate: float | None = _opt(None, "cost per second charged for the time left when the episode "
                                                     "ends early (force limit, divergence); ``None``: the worst-case "
                                                     "rate ``env.unwrapped.worst_cost_rate`` (see Episode End)",
                                               check=Number(zero=True, optional=True))
    gravity_compensation: bool = _opt(True, '``"torque"`` mode: add the env\'s gravity torques ``g(q)`` to ``a * '
                                            'torque_scale`` (so ``a = 0`` holds the arm); ``False``: raw torques')
    success: dict[str, float] | None = _opt(None, "overrides of the success criteria (``force_band``, "
                                                  "``overforce_margin``, ``position_tolerance``, ``min_fraction``; "
                                                  "see Success)")
    max_joint_speed: float = _opt(100.0, "rad/s (m/s) above which the simulation counts as diverged", check=Number())
    render_mode: str | None = _opt(None, '``"human"`` or ``"rgb_array"``')
    adaptation_obs: bool = _opt(False, "add the ``adapt`` block (filtered force error and rate, tracking error, "
                                       "online stiffness estimate, contact) to the observation")
    obs_history: int = _opt(0, "agent steps of ``adapt`` history appended (``adapt_history`` block; needs "
                               "``adaptation_obs``)")
    gain_rate_limit: float | None = _opt(None, "decades per second a gain may move (gains mode); ``None``: the "
                                               "action sets the gains at once", check=Number(optional=True))
    inner_loop: str = _opt("compiled", '``"compiled"`` (numba, engine/build.py) or ``"python"`` (the '
                                       'reference loop)')

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def resolve(cls, given: Mapping[str, Any], defaults: Mapping[str, Any] | None = None) -> SharedOptions:
        """The options from the keywords ``given`` (shared ones only) over the robot's ``defaults``,
        each checked; a ValueError names the keyword, the value and what is allowed."""
        opts = replace(cls(), **dict(defaults or {}))
        opts = replace(opts, **dict(given))
        opts._check()
        # A NumPy integer is allowed in; the env sizes its buffers and its spaces with the Python int.
        return replace(opts, obs_history=int(opts.obs_history))

    def _check(self) -> None:
        _choice("action_mode", self.action_mode, ACTION_MODES)
        _choice("inner_loop", self.inner_loop, INNER_LOOPS)
        if self.render_mode is not None:
            _choice("render_mode", self.render_mode, RENDER_MODES)
        if self.gains is not None and not isinstance(self.gains, Mapping):
            raise ValueError(f"gains={self.gains!r} must be a dict of gain name -> value")
        if not isinstance(self.randomize, (bool, str, Mapping)):
            raise ValueError(f"randomize={self.randomize!r} must be False, True, a family name or a dict name -> "
                             "[lo, hi]")
        if isinstance(self.randomize, str):
            from tt_envs.families import family_of

            family_of(self.randomize)  # names the families on a bad one
        if not _is_bool(self.gravity_compensation):
            raise ValueError(f"gravity_compensation={self.gravity_compensation!r} must be True or False")
        if not self.gravity_compensation and self.action_mode != "torque":
            raise ValueError(f"gravity_compensation=False needs action_mode='torque' (got {self.action_mode!r}): the "
                             "laws of the other modes always add g(q), as the paper's do")
        if self.impedance is not None:
            if not self.action_mode.startswith("impedance"):
                raise ValueError(f"impedance={self.impedance!r} is for action_mode='impedance' or "
                                 f"'impedance_variable' (got {self.action_mode!r})")
            from tt_envs.control.impedance import ImpedanceConfig

            ImpedanceConfig.of(self.impedance)  # names the bad key or value
        if not isinstance(self.adaptation_obs, bool):
            raise ValueError(f"adaptation_obs={self.adaptation_obs!r} must be True or False")
        if not is_integer(self.obs_history) or not 0 <= self.obs_history <= MAX_OBS_HISTORY:
            raise ValueError(f"obs_history={self.obs_history!r} must be an integer (int or NumPy integer, not a bool "
                             f"or a float) in 0..{MAX_OBS_HISTORY} (agent steps of the adapt block)")
        if self.obs_history > 0 and not self.adaptation_obs:
            raise ValueError(f"obs_history={self.obs_history!r} needs adaptation_obs=True (it stacks that block)")
        for f in fields(self):
            check = f.metadata["check"]
            if check is not None:
                check(f.name, getattr(self, f.name))
        if self.physics_dt < MIN_PHYSICS_DT:
            raise ValueError(f"physics_dt={self.physics_dt!r} must be >= {MIN_PHYSICS_DT} s: the episode log is "
                             "allocated up front, one row per physics step")
        steps = self.episode_length / self.physics_dt
        if steps > MAX_PHYSICS_STEPS:
            raise ValueError(f"episode_length={self.episode_length!r} s at physics_dt={self.physics_dt!r} s is "
                             f"{steps:.3g} physics steps; at most {MAX_PHYSICS_STEPS:.0e} (the episode log, one "
                             "row per physics step, is allocated up front)")
        if self.position_weight == 0 and self.force_weight == 0:
            raise ValueError("position_weight=0 and force_weight=0 make every reward 0; give one of them > 0")


def positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    """``value`` as a float if it is a real number (not a bool or a string), finite and > 0 (or
    >= 0); otherwise a ValueError naming the keyword."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) and not _is_numpy_real(value):
        raise ValueError(f"{name}={value!r} must be a number")
    v = float(value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name}={value!r} must be finite and {'>= 0' if allow_zero else '> 0'}")
    return v


def _is_bool(value: Any) -> bool:
    import numpy as np

    return isinstance(value, (bool, np.bool_))


def _is_numpy_real(value: Any) -> bool:
    import numpy as np

    return isinstance(value, (np.integer, np.floating))


def _choice(name: str, value: Any, allowed: tuple[Any, ...]) -> None:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name}={value!r} is not allowed; choose one of {list(allowed)}")


def _shown(value: Any) -> str:
    if isinstance(value, str):
        return f'``"{value}"``'
    if value is None or isinstance(value, bool):
        return f"``{value}``"
    return repr(value)


def argument_rows(defaults: Mapping[str, Any] | None = None, indent: str = "    ") -> str:
    """The shared keywords' rows of an ``## Arguments`` table, with the robot's ``defaults``."""
    defaults = dict(defaults or {})
    rows = []
    for f in fields(SharedOptions):
        default = defaults.get(f.name, f.default if f.default is not MISSING else None)
        rows.append(f"{indent}| {f.name} | {f.metadata['shown'] or _shown(default)} | {f.metadata['doc']} |")
    return "\n".join(rows) + "\n"


# The env docstrings' ``## Heading`` sections and Markdown tables, read back: tests/test_docstrings.py
# holds the tables equal to the code, and the docs site (docs/_ext/tt_docs.py) builds each env's page
# from them, so the page, the docstring and the code have one source.
def doc_sections(doc: str) -> dict[str, str]:
    """An env docstring split at its ``## Heading`` lines, dedented: ``{"": intro, "Action Space": ...}``
    in the docstring's order (each text without its heading line)."""
    import inspect

    sections: dict[str, list[str]] = {"": []}
    current = ""
    for line in inspect.cleandoc(doc or "").splitlines():
        if line.startswith("## "):
            current = line[3:].strip()
            sections[current] = []
        else:
            sections[current].append(line)
    return {name: "\n".join(lines).strip("\n") for name, lines in sections.items()}


def table_rows(text: str) -> list[list[str]]:
    """The rows of the Markdown table in ``text``, header first, cells stripped. A row whose first cell
    is empty continues the row above (a long meaning wrapped over two lines) and is merged into it."""
    rows: list[list[str]] = []
    for line in text.splitlines():
        line = line.strip()
        if not line.startswith("|") or line.startswith("|---"):
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        if rows and not cells[0]:
            rows[-1] = [" ".join(p for p in (a, b) if p) for a, b in zip(rows[-1], cells, strict=True)]
        else:
            rows.append(cells)
    return rows
