"""What every learner of ``tt-headroom learn`` shares (:mod:`studies.headroom.learners` describes them): the
settings, the features ``phi`` of the first agent step, the gain map held after it, the switch episode and a
cell's context (its best constant, the switch env and the training-scenario streams)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from studies.headroom.cells import Cell, HeadroomSettings, _scenario_items, base_kwargs, make_cells
from studies.headroom.episodes import _env_for, kwargs_json
from studies.headroom.identify import bias_range, cell_settings

#: Offset of the learners' training-scenario streams from ``--seed`` (a prime, apart from 7919 and 104729).
LEARNER_STREAM = 1299709

#: (name, meaning) of each entry of ``phi``, in order.
FEATURES: tuple[tuple[str, str], ...] = (
    ("log10_desired_force", "task block: log10 desired force (N)"),
    ("log10_amplitude", "task block: log10 trajectory amplitude (m)"),
    ("log10_period", "task block: log10 trajectory period (s)"),
    ("log10_stiffness_estimate", "adapt block at T_id: log10 online stiffness estimate / nominal"),
    ("contact_fraction", "adapt block at T_id: contact fraction"),
    ("log10_force_error", "log10 of the first step's force-error integral (-reward_force)"),
    ("log10_position_error", "log10 of the first step's tracking-error integral (-reward_position)"),
    ("log10_peak_force", "log10 of the first step's peak normal force / desired force"),
)


@dataclass(frozen=True)
class LearnSettings:
    t_id: float  # s: the identification step
    seeds: tuple[int, ...]
    learners: tuple[str, ...]
    label_scenarios: int  # sysid: M training scenarios with oracle labels
    label_replicas: int
    label_trials: int
    pool: int  # contextual: training scenarios the batches are drawn from
    batch: int  # contextual: scenarios per generation
    generations: int
    sigma: float  # contextual: CMA-ES step (log10 gain per standardised feature unit)
    budget_matched: bool = True
    # teacher_student: the defaults give sysid's default budget (100 x (1 + 8 x 2) = 1700 episodes)
    teacher_episodes: int = 1500  # PPO episodes (one decision each)
    teacher_rollout: int = 100  # episodes per PPO update
    teacher_span: float = 0.5  # decades of log10 gain either side of the best constant (action +-1)
    student_scenarios: int = 200  # probes labelled by the teacher


def sysid_episodes(ls: LearnSettings) -> int:
    """The sysid learner's episode count (probes and label trials): the budget teacher_student matches."""
    return ls.label_scenarios * (1 + ls.label_trials * ls.label_replicas)

# ------------------------------------------------------------------ the gain map and one episode
#: One dense layer of an ``"mlp"`` gain map: (weights as rows (outputs x inputs), biases).
Layer = tuple[tuple[tuple[float, ...], ...], tuple[float, ...]]


@dataclass(frozen=True)
class GainMap:
    """``phi -> log10 multipliers`` held after ``T_id`` (picklable: tuples only).

    ``kind``: ``"fixed"`` (``b``, whatever ``phi``: a label's trial), ``"linear"`` (``b + W z``), ``"knn"``
    (the mean label of the ``k`` training scenarios nearest in ``z``) or ``"mlp"`` (``b + f(z)``, ``f`` the
    ``layers`` with tanh between them and none after the last); ``z = (phi - mean) / std``."""

    kind: str
    b: tuple[float, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    mean: tuple[float, ...] = ()
    std: tuple[float, ...] = ()
    w: tuple[float, ...] = ()  # linear: W row-major (gains x features)
    train_z: tuple[float, ...] = ()  # knn: M x features, row-major
    train_y: tuple[float, ...] = ()  # knn: M x gains
    k: int = 1
    # z is clipped to the range the training features spanned: a feature beyond it (a scenario unlike any
    # trained on) does not extrapolate the map (a linear policy's unclipped extrapolation cost 5x the
    # constant on one PUMA held-out scenario).
    zlo: tuple[float, ...] = ()
    zhi: tuple[float, ...] = ()
    layers: tuple[Layer, ...] = ()  # mlp

    @classmethod
    def of(cls, d: Mapping[str, Any]) -> GainMap:
        """The map a learner file's ``gain_map`` entry (:func:`dataclasses.asdict`, lists in JSON) holds."""
        def tup(v: Any) -> Any:
            return tuple(tup(x) for x in v) if isinstance(v, (list, tuple)) else v

        return cls(**{k: tup(v) for k, v in d.items()})

    @classmethod
    def constant(cls, x: Sequence[float], decades: float) -> GainMap:
        """The gains ``x`` whatever ``phi``, in the cell's box of ``+-decades`` (a label's trial, a constant)."""
        n = len(x)
        return cls("fixed", tuple(float(v) for v in x), (-float(decades),) * n, (float(decades),) * n)

    def __call__(self, phi: np.ndarray) -> np.ndarray:
        n = len(self.b)
        if self.kind == "fixed":
            x = np.asarray(self.b, dtype=float)
        else:
            z = (np.asarray(phi, dtype=float) - np.asarray(self.mean)) / np.asarray(self.std)
            if self.zlo:
                z = np.clip(z, np.asarray(self.zlo), np.asarray(self.zhi))
            if self.kind == "linear":
                x = np.asarray(self.b) + np.asarray(self.w).reshape(n, -1) @ z
            elif self.kind == "knn":
                tz = np.asarray(self.train_z).reshape(-1, len(z))
                ty = np.asarray(self.train_y).reshape(-1, n)
                near = np.argsort(np.linalg.norm(tz - z, axis=1), kind="stable")[:self.k]
                x = ty[near].mean(axis=0)
            elif self.kind == "mlp":
                h = z
                for j, (w, c) in enumerate(self.layers):
                    h = np.asarray(w) @ h + np.asarray(c)
                    if j < len(self.layers) - 1:
                        h = np.tanh(h)
                x = np.asarray(self.b) + h
            else:
                raise ValueError(f"GainMap kind={self.kind!r}: allowed fixed, linear, knn, mlp")
        return np.clip(x, np.asarray(self.lo), np.asarray(self.hi))


@dataclass(frozen=True)
class SwitchTask:
    """One episode: the constant ``x0`` for the first agent step, then ``gmap(phi)`` to the end."""

    env_id: str
    env_kwargs_json: str  # agent_dt = T_id, adaptation_obs on
    x0: tuple[float, ...]
    gmap: GainMap | None  # None: a probe (stop after the first step, return phi)
    seed: int
    scenario: tuple[tuple[str, Any], ...] | None = None


@dataclass(frozen=True)
class SwitchResult:
    cost: float  # -return (the whole episode); nan for a probe
    penalised: bool  # ended at the force limit or diverged
    phi: tuple[float, ...]
    x1: tuple[float, ...]  # the gains switched to (empty: a probe, or the episode ended before T_id)
    ended_before_switch: bool


def features(env: Any, obs: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
    """``phi`` (:data:`FEATURES`) after the first agent step."""
    base = env.unwrapped
    blocks, at = {}, 0
    for name, size, _ in base.observation_layout:
        blocks[name] = np.asarray(obs[at:at + size], dtype=float)
        at += size
    task, adapt = blocks["task"], blocks["adapt"]
    fd = max(float(task[0]), 1e-9)
    return np.array([
        math.log10(fd), math.log10(max(float(task[1]), 1e-9)), math.log10(max(float(task[2]), 1e-9)),
        float(adapt[3]), float(adapt[4]),
        math.log10(1e-6 + max(-float(info["reward_force"]), 0.0)),
        math.log10(1e-6 + max(-float(info["reward_position"]), 0.0)),
        math.log10(1e-3 + max(float(info["max_normal_force"]), 0.0) / fd),
    ])


def run_switch(task: SwitchTask) -> SwitchResult:
    env = _env_for(task)
    base = env.unwrapped
    decades = float(base.gain_decades)
    options = None if task.scenario is None else {"scenario": dict(task.scenario)}
    env.reset(seed=int(task.seed), options=options)
    obs, reward, terminated, truncated, info = env.step(np.clip(np.asarray(task.x0) / decades, -1.0, 1.0))
    total = float(reward)
    phi = features(env, obs, info)
    if task.gmap is None:
        return SwitchResult(math.nan, False, tuple(phi.tolist()), (), bool(terminated or truncated))
    x1: tuple[float, ...] = ()
    early = bool(terminated or truncated)
    if not early:
        x = task.gmap(phi)
        x1 = tuple(float(v) for v in x)
        action = np.clip(x / decades, -1.0, 1.0)
        while not (terminated or truncated):
            _, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
    metrics = info.get("episode_metrics", {})
    cost = float(metrics.get("cost", -total))
    pen = bool(metrics.get("diverged", 0.0) or metrics.get("force_limit_exceeded", 0.0))
    return SwitchResult(cost if math.isfinite(cost) else 1e12, pen, tuple(phi.tolist()), x1, early)


# ------------------------------------------------------------------ a cell's context
@dataclass
class CellContext:
    cell: Cell
    doc: dict[str, Any]
    settings: HeadroomSettings
    law: str
    names: list[str]
    x_best: np.ndarray
    decades: float
    key: str  # the switch env's keywords (JSON)
    bias: tuple[float, float]

    @classmethod
    def of(cls, doc: dict[str, Any], t_id: float) -> CellContext:
        cell = make_cells([doc["robot"]], [doc["family"]])[0]
        settings = cell_settings(doc)
        law = doc["best_constant_law"]
        ld = doc["laws"][law]
        names = list(ld["log10_multipliers"])
        decades = float(ld["gain_decades"])
        kw = base_kwargs(cell, settings, law, decades)
        kw.update(agent_dt=float(t_id), adaptation_obs=True)
        return cls(cell, doc, settings, law, names, np.array([float(ld["log10_multipliers"][g]) for g in names]),
                   decades, kwargs_json(kw), bias_range(cell, settings, law, decades))

    def heldout_tasks(self, gmap: GainMap) -> list[SwitchTask]:
        return [SwitchTask(self.cell.env_id, self.key, tuple(self.x_best), gmap, self.settings.eval_seed + i,
                           _scenario_items(self.cell, i)) for i in range(len(self.cell.heldout.scenarios))]

    def training_stream(self, seed: int, n: int, offset: int = 0) -> list[int]:
        """Scenario seeds ``[offset, offset + n)`` of learner seed ``seed``'s stream, never a held-out seed."""
        from agents.tune import training_seeds as stream

        bad = self.cell.forbidden_seeds(self.settings.eval_seed)
        seeds = [s for s in stream(self.settings.seed + LEARNER_STREAM + 1000 * seed, offset + n + len(bad))
                 if s not in bad]
        return list(dict.fromkeys(seeds))[offset:offset + n]

    def scenarios_of(self, seeds: Sequence[int]) -> list[dict[str, Any]]:
        """The training scenario each seed draws (the training env's randomisation, the cell's family)."""
        import gymnasium as gym

        from studies.headroom.cells import train_kwargs

        env = gym.make(self.cell.env_id, **train_kwargs(self.cell, self.settings, self.law, self.decades))
        try:
            out = []
            for s in seeds:
                env.reset(seed=int(s))
                out.append({k: v for k, v in env.unwrapped.scenario.items() if k != "name"})
        finally:
            env.close()
        return out

    def train_tasks(self, seeds: Sequence[int], scen: Sequence[Mapping[str, Any]], gmap: GainMap | None
                    ) -> list[SwitchTask]:
        return [SwitchTask(self.cell.env_id, self.key, tuple(self.x_best), gmap, int(s), tuple(sorted(sc.items())))
                for s, sc in zip(seeds, scen, strict=True)]


def _standardise(phis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean, std = phis.mean(axis=0), phis.std(axis=0)
    return mean, np.where(std > 1e-9, std, 1.0)  # a feature that does not vary: z = 0 everywhere
