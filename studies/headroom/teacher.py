"""``teacher_student``: a privileged PPO teacher and a student that reads the first second (issue 22, part 3;
in the spirit of RMA, Kumar et al. 2021, *Rapid Motor Adaptation for Legged Robots*).

It has the shape of the other learners (:mod:`studies.headroom.learners`): the best constant for ``T_id``,
then one switch to ``g(phi)`` held to the end. ``g`` is learnt in two phases, on training draws only:

1. *Teacher* (SB3 PPO, privileged). :class:`TeacherEnv` is a contextual bandit, one decision per episode:
   ``reset`` takes the next of ``--teacher-episodes`` training scenarios of the learner seed's stream, and
   the observation is that scenario's privileged context (:func:`privileged_context`), standardised with
   constants of the same scenarios. The action ``a`` in ``[-1, 1]^n`` sets the gains
   ``x = clip(x_best + span a, -decades, decades)`` (``span``: ``--teacher-span``) that the switch episode
   holds from ``T_id`` on (the first step is the constant's, as in deployment), with the scenario's own
   training seed; the reward is ``-min(cost, cap) / scale`` (``scale``: the best constant's training
   objective in the cell file; ``cap = COST_CAP x scale``, so that one episode at the force limit, whose
   cost is hundreds of times a finished one's, does not swamp the value function). ``a = 0`` is exactly the
   best constant, and PPO's initial Gaussian mean is 0. The envs run in SB3's ``SubprocVecEnv`` (one per
   runner worker that divides ``--teacher-rollout``; ``DummyVecEnv`` for one), env ``k`` of ``K`` taking
   scenarios ``k, k + K, ...``, so every scenario is one episode; the result depends on ``K``
   (``--workers``), as the rollout's order does, and is the same on a rerun with the same ``--workers``.
2. *Student* (the adaptation step). ``--student-scenarios`` further training scenarios are probed (the
   constant for ``T_id``, then stop: their ``phi``) and labelled with the teacher's deterministic gains on
   their privileged context. An MLP ``phi -> gains`` (:data:`STUDENT_HIDDEN`, tanh), on ``phi`` standardised
   and clipped to its training range like the other maps, is fitted by MSE on the labels; its weight decay
   and epochs are chosen on a validation split of those scenarios (:data:`STUDENT_VALIDATION`) against the
   training labels' mean on the same split, and the mean is kept unless the MLP predicts the held-back
   labels better (as :func:`studies.headroom.learners.fit_lookup` keeps its ``"mean"`` candidate). The
   chosen model is refitted on all of them. The map (kind ``"mlp"`` or ``"fixed"``) is evaluated in NumPy.

The privileged context is the scenario itself (``privileged_state()`` is the scenario read at the tool's
position now, which a decision at ``t = 0`` would only read at the start): every numeric parameter, the
positive ones (:data:`LOG_PARAMETERS`) in log10, and per family key (:data:`tt_envs.families.FEATURE_KEYS`)
the number of records, the mean of each field and the range of its effect field (:data:`EFFECT_FIELD`).
The sensor bias is left out: the identifiable oracle treats it as not identifiable (its replicas re-draw
it), and a teacher that fits gains to each episode's bias draw would hand the student labels it has no way
to reproduce.

Budget: teacher episodes + probes, one probe one episode (as sysid counts its probes). The defaults
(1500 + 200) equal sysid's default 1700; ``tt-headroom learn`` sets ``--teacher-episodes`` to sysid's
budget minus ``--student-scenarios`` unless given, so the two stay matched (Stewart: ``--label-trials 6``,
1100 + 200 = 1300) and share the budget-matched constant. Scenario seeds: the learner seed's stream
(:meth:`~studies.headroom.switch.CellContext.training_stream`) from ``--label-scenarios + --pool`` on, past
sysid's labels and contextual's pool: the teacher's first, then the student's; never a held-out seed.

Recorded per seed (beside what every learner records): the teacher's curve (per PPO rollout: mean reward,
mean cost, episodes at the force limit, the policy's standard deviation), its mean cost over the last
rollout, its own gains and costs on the held-out scenarios (privileged; scored only, never chosen on, and
like every held-out episode not counted in the budget), the context's names and standardisation, the
student's labels, features and validation errors (the MLP's candidates and the mean's), which model was
chosen, and the wall times.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import numbers
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from studies.headroom.episodes import Runner
from studies.headroom.switch import (
    CellContext,
    GainMap,
    LearnSettings,
    SwitchTask,
    _standardise,
    run_switch,
)
from tt_envs.families import FEATURE_KEYS

#: Positive scenario parameters read in log10 (they span decades, or act as factors).
LOG_PARAMETERS = frozenset({"stiffness", "damping", "sensor_noise", "disturbance_amplitude",
                            "disturbance_frequency", "trajectory_amplitude", "trajectory_period", "desired_force"})
#: Scenario entries the teacher does not see (why the bias: the module's docstring).
HIDDEN = frozenset({"name", "sensor_bias"})
#: The field of a family record that carries its effect (its min and max over the records enter the context).
EFFECT_FIELD = {"stiffness_patches": "stiffness", "friction_patches": "friction", "grooves": "depth",
                "force_bursts": "force", "force_steps": "force"}
#: A penalised episode's reward is floored at ``-COST_CAP`` (cost in units of the best constant's objective).
COST_CAP = 10.0
#: PPO's settings (SB3 names; the rollout, batch and environment count follow ``--teacher-rollout`` and the
#: workers). ``gamma`` is 0 because every episode is one step. ``log_std_init = -1``: a standard deviation of
#: 0.37 in ``a``, 0.18 decades at the default span, about the spread of sysid's oracle labels (0.2 decades).
PPO_SETTINGS: dict[str, Any] = {"learning_rate": 1e-3, "n_epochs": 10, "gamma": 0.0, "gae_lambda": 1.0,
                                "clip_range": 0.2, "ent_coef": 0.0, "vf_coef": 0.5, "max_grad_norm": 0.5,
                                "net_arch": [32, 32], "log_std_init": -1.0}
STUDENT_HIDDEN = (32, 32)
STUDENT_DECAYS = (0.0, 1e-3, 1e-2, 1e-1)  # AdamW weight decay candidates
STUDENT_EPOCHS = (100, 300, 1000)  # full-batch steps: the candidates are checkpoints of one run per decay
STUDENT_LR = 1e-2
STUDENT_VALIDATION = 0.25  # share of the student's scenarios held back to choose the model
#: Tags of the seeds the teacher and the student draw from (``default_rng([..., TAG])``): "ppo", "stdt".
PPO_TAG, STUDENT_TAG = 0x70706F, 0x73746474


# ------------------------------------------------------------------ the privileged context
def privileged_context(scenario: Mapping[str, Any]) -> tuple[list[str], list[float]]:
    """(names, values) of a scenario's privileged context (the module's docstring), in sorted key order."""
    names: list[str] = []
    values: list[float] = []
    for key in sorted(scenario):
        v = scenario[key]
        if key in HIDDEN:
            continue
        if key in FEATURE_KEYS:
            fields = [f for f, _ in FEATURE_KEYS[key]]
            recs = list(v)
            eff = EFFECT_FIELD[key]

            def val(r: Mapping[str, Any], f: str) -> float:
                x = float(r[f])
                return math.log10(max(x, 1e-12)) if f == "stiffness" else x

            names += [f"{key}.count", *(f"{key}.mean_{f}" for f in fields), f"{key}.min_{eff}", f"{key}.max_{eff}"]
            values.append(float(len(recs)))
            values += [float(np.mean([val(r, f) for r in recs])) if recs else 0.0 for f in fields]
            values += [min(val(r, eff) for r in recs), max(val(r, eff) for r in recs)] if recs else [0.0, 0.0]
        elif isinstance(v, numbers.Real) and not isinstance(v, bool):
            if key in LOG_PARAMETERS:
                names.append(f"log10_{key}")
                values.append(math.log10(max(float(v), 1e-12)))
            else:
                names.append(key)
                values.append(float(v))
    return names, values


def contexts(scenarios: Sequence[Mapping[str, Any]], names: Sequence[str] | None = None
             ) -> tuple[list[str], np.ndarray]:
    """The contexts of ``scenarios`` (rows), all with the same names (``names``, or the first one's)."""
    rows = []
    for sc in scenarios:
        n, v = privileged_context(sc)
        if names is None:
            names = n
        if n != list(names):
            raise ValueError(f"a scenario's privileged context has the entries {n}, expected {list(names)}")
        rows.append(v)
    return list(names or []), np.asarray(rows, dtype=float)


# ------------------------------------------------------------------ the teacher's env
def teacher_gains(x_best: Sequence[float], span: float, decades: float, a: np.ndarray) -> np.ndarray:
    """The gains (log10 multipliers) of action ``a``: ``a = 0`` is ``x_best`` exactly."""
    a = np.clip(np.asarray(a, dtype=float), -1.0, 1.0)
    return np.clip(np.asarray(x_best, dtype=float) + span * a, -decades, decades)


@dataclass(frozen=True)
class TeacherSpec:
    """What one :class:`TeacherEnv` needs (picklable: it travels to ``SubprocVecEnv``'s processes)."""

    env_id: str
    env_kwargs_json: str  # the switch env's (CellContext.key)
    x_best: tuple[float, ...]
    decades: float
    span: float
    scale: float
    cap: float  # cost at which the reward is floored
    seeds: tuple[int, ...]  # the scenarios' training seeds, in the order reset takes them
    scenarios: tuple[tuple[tuple[str, Any], ...], ...]  # pinned scenario items
    contexts: tuple[tuple[float, ...], ...]  # standardised privileged contexts


class TeacherEnv(gym.Env):
    """One decision per episode on the next training scenario (the module's docstring)."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, teacher: TeacherSpec):
        self.teacher = teacher
        n, d = len(teacher.x_best), len(teacher.contexts[0])
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (d,), dtype=np.float32)
        self._next = 0
        self._current: int | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        j = self._next
        self._next += 1
        if j >= len(self.teacher.seeds):
            # A vector env resets an env as soon as its episode ends, so the last reset finds no scenario left;
            # stepping it is an error (step), which an exact episode count never does.
            self._current = None
            return np.zeros(self.observation_space.shape, dtype=np.float32), {}
        self._current = j
        return np.asarray(self.teacher.contexts[j], dtype=np.float32), {}

    def task(self, action: np.ndarray) -> SwitchTask:
        """The switch episode of ``action`` on the current scenario."""
        if self._current is None:
            raise RuntimeError(f"TeacherEnv: all {len(self.teacher.seeds)} training scenarios are used")
        t, j = self.teacher, self._current
        x = teacher_gains(t.x_best, t.span, t.decades, action)
        return SwitchTask(t.env_id, t.env_kwargs_json, t.x_best, GainMap.constant(x, t.decades),
                          int(t.seeds[j]), t.scenarios[j])

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        task = self.task(action)
        j = self._current
        res = run_switch(task)
        self._current = None
        reward = -min(res.cost, self.teacher.cap) / self.teacher.scale
        obs = np.asarray(self.teacher.contexts[j], dtype=np.float32)
        return obs, reward, True, False, {"seed": task.seed, "cost": res.cost, "penalised": res.penalised,
                                          "reward": reward, "x": list(task.gmap.b)}


def teacher_specs(ctx: CellContext, ls: LearnSettings, seeds: Sequence[int], scen: Sequence[Mapping[str, Any]],
                  z: np.ndarray, n_envs: int) -> list[TeacherSpec]:
    """One spec per env: env ``k`` takes scenarios ``k, k + n_envs, ...`` (every scenario once)."""
    scale = _scale(ctx)
    items = [tuple(sorted(sc.items())) for sc in scen]
    return [TeacherSpec(ctx.cell.env_id, ctx.key, tuple(ctx.x_best.tolist()), ctx.decades, float(ls.teacher_span),
                        scale, COST_CAP * scale, tuple(int(s) for s in seeds[k::n_envs]), tuple(items[k::n_envs]),
                        tuple(tuple(map(float, r)) for r in z[k::n_envs])) for k in range(n_envs)]


def _scale(ctx: CellContext) -> float:
    """The reward's unit: the best constant's training objective (training scenarios only)."""
    v = float(ctx.doc["laws"][ctx.law].get("training_objective", 1.0))
    return v if math.isfinite(v) and v > 0 else 1.0


def n_envs_for(rollout: int, workers: int) -> int:
    """The most envs (at most ``workers``) that split a rollout evenly: every rollout is exactly ``rollout``."""
    return max(d for d in range(1, max(1, workers) + 1) if rollout % d == 0)


# ------------------------------------------------------------------ the student
@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    """Torch on one thread: for nets of 32 units a second thread only waits (on 2 shared cores the student's
    fit took 15x longer), and one thread keeps a rerun's numbers."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def mlp_gain_map(linears: Sequence[tuple[np.ndarray, np.ndarray]], b: Sequence[float], lo: Sequence[float],
                 hi: Sequence[float], mean: Sequence[float], std: Sequence[float], zlo: Sequence[float],
                 zhi: Sequence[float]) -> GainMap:
    """A ``"mlp"`` gain map ``b + f(z)`` from dense layers ``(W, c)`` (``W``: outputs x inputs)."""
    layers = tuple((tuple(tuple(float(v) for v in row) for row in np.asarray(w, dtype=float)),
                    tuple(float(v) for v in np.asarray(c, dtype=float))) for w, c in linears)
    t = lambda v: tuple(float(x) for x in v)  # noqa: E731
    return GainMap("mlp", t(b), t(lo), t(hi), t(mean), t(std), zlo=t(zlo), zhi=t(zhi), layers=layers)


def _net(n_in: int, n_out: int) -> Any:
    import torch

    sizes = [n_in, *STUDENT_HIDDEN, n_out]
    mods: list[Any] = []
    for j in range(len(sizes) - 1):
        mods.append(torch.nn.Linear(sizes[j], sizes[j + 1]))
        if j < len(sizes) - 2:
            mods.append(torch.nn.Tanh())
    return torch.nn.Sequential(*mods).double()


def _linears(net: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    import torch

    return [(m.weight.detach().numpy().copy(), m.bias.detach().numpy().copy()) for m in net
            if isinstance(m, torch.nn.Linear)]


def train_mlp(phis: np.ndarray, labels: np.ndarray, decay: float, epochs: Sequence[int], seed: int
              ) -> dict[int, GainMap]:
    """The student MLP fitted on ``(phis, labels)`` by full-batch AdamW, as a gain map at each of ``epochs``.

    Inputs: ``phi`` standardised (and clipped to this fit's range at use); targets: the labels standardised
    per gain, the scaling folded into the last layer so the map returns log10 multipliers."""
    import torch

    mean, std = _standardise(phis)
    z = (phis - mean) / std
    ym, ys = labels.mean(axis=0), labels.std(axis=0)
    ys = np.where(ys > 1e-9, ys, 1.0)
    lo, hi = labels.min(axis=0), labels.max(axis=0)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        net = _net(z.shape[1], labels.shape[1])
    zt, tt = torch.as_tensor(z, dtype=torch.float64), torch.as_tensor((labels - ym) / ys, dtype=torch.float64)
    opt = torch.optim.AdamW(net.parameters(), lr=STUDENT_LR, weight_decay=float(decay))
    out: dict[int, GainMap] = {}
    for e in range(1, max(epochs) + 1):
        opt.zero_grad()
        loss = torch.mean((net(zt) - tt) ** 2)
        loss.backward()
        opt.step()
        if e in epochs:
            lin = _linears(net)
            w, c = lin[-1]
            lin[-1] = (w * ys[:, None], c * ys)
            out[e] = mlp_gain_map(lin, ym, lo, hi, mean, std, z.min(axis=0), z.max(axis=0))
    return out


def fit_student(phis: np.ndarray, labels: np.ndarray, seed: int) -> tuple[GainMap, dict[str, Any]]:
    """The student map and how it was chosen (``chosen``: ``"mean"`` or ``"mlp decay=.. epochs=.."``)."""
    with _one_thread():
        return _fit_student(np.asarray(phis, dtype=float), np.asarray(labels, dtype=float), seed)


def _fit_student(phis: np.ndarray, labels: np.ndarray, seed: int) -> tuple[GainMap, dict[str, Any]]:
    n = len(phis)
    perm = np.random.default_rng([int(seed), STUDENT_TAG]).permutation(n)
    nv = min(n - 2, max(1, round(STUDENT_VALIDATION * n)))
    val, tr = perm[:nv], perm[nv:]

    def mse(pred: np.ndarray) -> float:
        return float(np.mean((pred - labels[val]) ** 2))

    # The mean first: on a tie (labels the features do not explain) the constant is kept.
    cands: dict[str, float] = {"mean": mse(np.broadcast_to(labels[tr].mean(axis=0), labels[val].shape))}
    par: dict[str, tuple[float, int]] = {}
    for decay in STUDENT_DECAYS:
        for e, g in train_mlp(phis[tr], labels[tr], decay, STUDENT_EPOCHS, seed).items():
            name = f"mlp decay={decay:g} epochs={e}"
            cands[name] = mse(np.array([g(p) for p in phis[val]]))
            par[name] = (decay, e)
    chosen = min(cands, key=lambda k: cands[k])
    if chosen == "mean":
        gmap = GainMap("fixed", tuple(labels.mean(axis=0).tolist()), tuple(labels.min(axis=0).tolist()),
                       tuple(labels.max(axis=0).tolist()))
    else:
        decay, e = par[chosen]
        gmap = train_mlp(phis, labels, decay, (e,), seed)[e]
    return gmap, {"chosen": chosen, "validation_mse": cands[chosen], "mean_validation_mse": cands["mean"],
                  "best_mlp_validation_mse": min(v for k, v in cands.items() if k != "mean"),
                  "candidates": cands, "n_train": len(tr), "n_validation": len(val),
                  "validation_index": [int(i) for i in val], "hidden": list(STUDENT_HIDDEN), "lr": STUDENT_LR}


# ------------------------------------------------------------------ the learner
def learn_teacher_student(ctx: CellContext, ls: LearnSettings, seed: int, runner: Runner, bar: Any
                          ) -> dict[str, Any]:
    """The learner's entry (``gmap``, ``episodes`` and what a reader needs: the module's docstring)."""
    with _one_thread():
        return _learn(ctx, ls, seed, runner, bar)


def _learn(ctx: CellContext, ls: LearnSettings, seed: int, runner: Runner, bar: Any) -> dict[str, Any]:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    t0 = time.perf_counter()
    offset = ls.label_scenarios + ls.pool  # past sysid's labels and contextual's pool
    t_seeds = ctx.training_stream(seed, ls.teacher_episodes, offset=offset)
    s_seeds = ctx.training_stream(seed, ls.student_scenarios, offset=offset + ls.teacher_episodes)
    t_scen, s_scen = ctx.scenarios_of(t_seeds), ctx.scenarios_of(s_seeds)
    names, t_raw = contexts(t_scen)
    _, s_raw = contexts(s_scen, names)
    c_mean, c_std = _standardise(t_raw)
    t_z, s_z = (t_raw - c_mean) / c_std, (s_raw - c_mean) / c_std

    n_envs = n_envs_for(ls.teacher_rollout, runner.workers)
    specs = teacher_specs(ctx, ls, t_seeds, t_scen, t_z, n_envs)
    fns = [functools.partial(TeacherEnv, s) for s in specs]
    ppo_seed = int(np.random.default_rng([ctx.settings.seed, seed, PPO_TAG]).integers(2**31 - 1))
    batch = ls.teacher_rollout // 2 if ls.teacher_rollout % 2 == 0 else ls.teacher_rollout

    class Recorder(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.episodes: list[dict[str, Any]] = []
            self.rollouts: list[tuple[int, float]] = []  # (episodes so far, the policy's mean std in a)

        def _on_step(self) -> bool:
            infos = self.locals["infos"]
            self.episodes += [{k: i[k] for k in ("seed", "cost", "penalised", "reward")} for i in infos]
            bar.update(len(infos))
            return True

        def _on_rollout_end(self) -> None:
            self.rollouts.append((len(self.episodes), float(torch.exp(self.model.policy.log_std.detach()).mean())))

    venv = DummyVecEnv(fns) if n_envs == 1 else SubprocVecEnv(fns)
    try:
        ppo = {k: v for k, v in PPO_SETTINGS.items() if k not in ("net_arch", "log_std_init")}
        model = PPO("MlpPolicy", venv, n_steps=ls.teacher_rollout // n_envs, batch_size=batch, seed=ppo_seed,
                    device="cpu", verbose=0, **ppo,
                    policy_kwargs={"net_arch": {"pi": list(PPO_SETTINGS["net_arch"]),
                                                "vf": list(PPO_SETTINGS["net_arch"])},
                                   "log_std_init": PPO_SETTINGS["log_std_init"]})
        rec = Recorder()
        model.learn(total_timesteps=ls.teacher_episodes, callback=rec)
        if model.num_timesteps != ls.teacher_episodes or len(rec.episodes) != ls.teacher_episodes:
            raise RuntimeError(f"the teacher ran {model.num_timesteps} episodes, not {ls.teacher_episodes}")
        t_teacher = time.perf_counter() - t0

        def gains(z: np.ndarray) -> np.ndarray:
            """The teacher's gains on standardised contexts (rows): its Gaussian's mean, no exploration."""
            acts = model.predict(np.asarray(z, dtype=np.float32), deterministic=True)[0]
            return np.array([teacher_gains(ctx.x_best, ls.teacher_span, ctx.decades, a) for a in acts])

        labels = gains(s_z)
        # Scored on the held-out scenarios with their privileged context, never chosen on: how much of the
        # learner's result is the teacher's and how much the student's reading of phi.
        _, h_raw = contexts(ctx.cell.heldout.scenarios, names)
        h_x = gains((h_raw - c_mean) / c_std)
    finally:
        venv.close()
    if list(map(int, (e["seed"] for e in rec.episodes))) != [int(s) for s in t_seeds]:
        raise RuntimeError("the teacher's episodes are not its scenarios in order")
    h_tasks = [dataclasses.replace(t, gmap=GainMap.constant(x, ctx.decades))
               for t, x in zip(ctx.heldout_tasks(GainMap.constant(ctx.x_best, ctx.decades)), h_x,
                               strict=True)]
    h_res = runner.run(h_tasks, fn=run_switch)

    t1 = time.perf_counter()
    probes = runner.run(ctx.train_tasks(s_seeds, s_scen, None), fn=run_switch)
    bar.update(len(probes))
    phis = np.array([p.phi for p in probes])
    gmap, fit = fit_student(phis, labels, int(np.random.default_rng([ctx.settings.seed, seed, STUDENT_TAG])
                                                  .integers(2**31 - 1)))
    curve = []
    start = 0
    for j, (end, std) in enumerate(rec.rollouts):
        eps = rec.episodes[start:end]
        curve.append({"rollout": j, "episodes": end, "mean_reward": float(np.mean([e["reward"] for e in eps])),
                      "mean_cost": float(np.mean([e["cost"] for e in eps])),
                      "penalised": int(sum(e["penalised"] for e in eps)), "policy_std": std})
        start = end
    last = rec.episodes[-ls.teacher_rollout:]
    return {
        "gmap": gmap, "episodes": ls.teacher_episodes + len(probes), "fit": fit,
        "teacher": {
            "episodes": ls.teacher_episodes, "curve": curve,
            "last_rollout_mean_cost": float(np.mean([e["cost"] for e in last])),
            "last_rollout_penalised": int(sum(e["penalised"] for e in last)),
            "heldout_costs": [r.cost for r in h_res], "heldout_ended_early": [r.penalised for r in h_res],
            "heldout_x": h_x.tolist(),
            "context": {"names": names, "mean": c_mean.tolist(), "std": c_std.tolist()},
            "scale": specs[0].scale, "cap": specs[0].cap, "span": ls.teacher_span, "n_envs": n_envs,
            "n_steps": ls.teacher_rollout // n_envs, "batch_size": batch, "ppo_seed": ppo_seed,
            "ppo": PPO_SETTINGS, "wall_time_s": t_teacher},
        "teacher_seeds": [int(s) for s in t_seeds], "student_seeds": [int(s) for s in s_seeds],
        "labels": labels.tolist(), "training_phi": phis.tolist(),
        "student_wall_time_s": time.perf_counter() - t1,
    }
