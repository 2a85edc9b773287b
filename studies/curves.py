"""``tt-curves``: learning curves of ``tt-train`` runs, seeds banded, beside the constant baselines.

    tt-curves search --config configs/train/puma_torque.yaml --episodes 80 \\
        --grid hyperparameters.learning_rate=3e-4,1e-3 policy_kwargs.log_std_init=-3,-2,-1
    tt-curves train --config configs/train/puma_torque.yaml --seeds 0 1 2      # -> models/action-spaces/
    tt-curves baselines --robot puma planar                                    # -> results/action-spaces/
    tt-curves report                                            # a figure per robot, the table, JSON

``train`` runs one config for several seeds into ``ROOT/NAME/seedS``; it is resumable: a finished seed
is skipped, an interrupted one continues from its last checkpoint (``tt-train --resume``). The curve is
the run's ``eval/evaluations.npz`` (the held-out cost before training and every ``eval_freq`` steps,
with the training episodes, safety terminations and wall time at each point; ``agents.callbacks``).

Its x axis is **simulated episodes**: agent steps x ``agent_dt`` / ``episode_length``, the simulated
time a robot would spend, the same for a per-step and a per-episode agent; finished training episodes
differ from it where safety terminations end episodes early (both are in the JSON). Wall time is the
training process's, without the held-out evaluations.

``search`` trains every point of a grid for a short budget (``eval`` off: the held-out set plays no
part) and scores it on validation scenarios of the training distribution (``randomize`` draws with
seeds :data:`VALIDATION_SEED` + k, which no training worker and no held-out set uses); it writes
``search.json`` and ``search.md``; the configs take the winner by hand (their header says so).

``baselines`` evaluates the paper's HC and TT and the tuned constants of ``tt-headroom``'s stationary
cell (both laws) on the held-out set, with the seeding the runs' final evaluation uses; ``report``
simulates nothing: it reads the committed runs and baselines (``make eval``).
"""

from __future__ import annotations

import argparse
import functools
import itertools
import json
import math
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import ConfigError, cli_overrides, load_config, read_yaml, yaml_load
from baselines.cli import OneLineArgumentParser, OutputDirError, check_output_dir, fail, positive_int
from baselines.io import atomic_write_bytes, atomic_write_json, atomic_write_text

#: Validation scenarios: ``reset(seed=VALIDATION_SEED + k)`` of the training distribution.
VALIDATION_SEED = 900_000
DEFAULT_ROOT = Path("models/action-spaces")
DEFAULT_RESULTS = Path("results/action-spaces")
#: "Within 5 % of the best constant": the second threshold of the table.
NEAR_BEST = 1.05
#: The action-space study's modes (config ``ROBOT_MODE``, ``ROBOT_MODE_sac`` for SAC), in the order of the
#: figure's colours and the table's rows.
MODE_ORDER = ("torque", "impedance", "impedance_variable", "residual_tt", "residual_hc", "gains_step",
              "gains_episode")
#: Line style of each algorithm in the figures (the colour is the mode's).
ALGORITHM_STYLE = {"PPO": "-", "SAC": "--"}
#: Baseline keys, their labels and line styles in the figure.
BASELINE_LINES = {
    "paper_hc": ("paper HC", ":"), "paper_tt": ("paper TT", "--"),
    "tuned_hc": ("tuned HC", "-."), "tuned_tt": ("tuned TT (best constant)", (0, (5, 1))),
    "floor": ("floor", (0, (1, 3))),
}


# --------------------------------------------------------------------------------------------- runs ---


@dataclass(frozen=True)
class RunCurve:
    """One run's learning curve and final evaluation (all lists have one entry per evaluation)."""

    run: str  # the run directory
    name: str  # the config's name, e.g. puma_torque
    env_id: str
    algorithm: str  # PPO or SAC
    seed: int
    heldout: str
    episodes_per_step: float  # agent_dt / episode_length: simulated episodes per agent step
    sim_episodes: list[float]  # timesteps x episodes_per_step at each evaluation
    timesteps: list[int]
    train_episodes: list[float]  # finished training episodes (nan: a run from before these were logged)
    train_wall_s: list[float]
    safety_terminations: list[float]  # cumulative, in training
    mean_cost: list[float]  # held-out mean cost at each evaluation
    final_costs: list[float]  # the final model, per held-out scenario (train_summary.json)
    final_safety: list[bool]  # which of those ended on the force limit or diverged
    # The final model's peak normal force per held-out scenario over that scenario's desired force (nan:
    # not recorded, or the set is unreadable here): below 1 the tool never pressed as hard as asked, 5 is
    # the default force limit. It tells an agent that lets go of the surface from one that presses too hard.
    final_peak_force_ratio: list[float]
    total_timesteps: int
    total_episodes: int
    total_safety_terminations: int
    train_wall_time_s: float

    @property
    def final_mean(self) -> float:
        return float(np.mean(self.final_costs))


def load_run(run_dir: str | Path) -> RunCurve:
    """A finished ``tt-train`` run with a held-out learning curve; errors name the file and what is missing."""
    run_dir = Path(run_dir)
    cfg_path, npz, summary_path = run_dir / "config.yaml", run_dir / "eval" / "evaluations.npz", \
        run_dir / "train_summary.json"
    for path in (cfg_path, npz, summary_path):
        if not path.is_file():
            raise ConfigError(f"{path} is missing: {run_dir} is not a finished tt-train run with eval.heldout "
                              "(tt-curves train writes them)")
    cfg = read_yaml(cfg_path)
    summary = json.loads(summary_path.read_text())
    if "final_heldout" not in summary:
        raise ConfigError(f"{summary_path}: no final_heldout (the run had no eval.heldout)")
    kw = cfg["env_kwargs"]
    agent_dt, episode_length = _timing(cfg["env_id"], kw)
    with np.load(npz) as data:
        n = len(data["timesteps"])
        extra = {k: (data[k].astype(float).tolist() if k in data.files else [math.nan] * n)
                 for k in ("episodes", "train_wall_s", "safety_terminations")}
        timesteps = [int(t) for t in data["timesteps"]]
        mean_cost = [float(-np.mean(r)) for r in data["results"]]
    rows = summary["final_heldout"]["per_scenario"]
    desired = _desired_forces(summary["final_heldout"]["set"], cfg["env_id"], [str(r["name"]) for r in rows])
    return RunCurve(
        run=str(run_dir), name=cfg["name"], env_id=cfg["env_id"], algorithm=str(cfg.get("algorithm", "PPO")),
        seed=int(cfg["seed"]),
        heldout=summary["final_heldout"]["set"],
        episodes_per_step=agent_dt / episode_length,
        sim_episodes=[t * agent_dt / episode_length for t in timesteps], timesteps=timesteps,
        train_episodes=extra["episodes"], train_wall_s=extra["train_wall_s"],
        safety_terminations=extra["safety_terminations"], mean_cost=mean_cost,
        final_costs=[float(r["cost"]) for r in rows],
        final_safety=[bool(r["diverged"] or r["force_limit_exceeded"]) for r in rows],
        final_peak_force_ratio=[float(r.get("max_normal_force", math.nan)) / f for r, f in
                                zip(rows, desired, strict=True)],
        total_timesteps=int(summary["timesteps"]), total_episodes=int(summary["episodes"]),
        total_safety_terminations=int(summary.get("safety_terminations", -1)),
        train_wall_time_s=float(summary.get("train_wall_time_s", summary["wall_time_s"])),
    )


def _desired_forces(heldout: str, env_id: str, names: Sequence[str]) -> list[float]:
    """The desired force (N) of each named held-out scenario: the scenario's own, else the set's keywords',
    else the env's default; nan for every one where the set cannot be read here (a run evaluated on a file
    that is not on this machine)."""
    by_name = _desired_forces_of_set(heldout, env_id)
    if by_name is None:
        return [math.nan] * len(names)
    return [by_name.get(n, math.nan) for n in names]


@functools.cache
def _desired_forces_of_set(heldout: str, env_id: str) -> dict[str, float] | None:
    """Scenario name -> desired force for one held-out set; None where the set cannot be read here. Cached
    because every run of a robot shares its set; :func:`find_runs` clears it, so each report reads each
    set once, as it is then (a set edited between two reports in one process is re-read)."""
    from baselines.heldout import robot_of_env_id
    from tt_envs import registry
    from tt_envs.scenarios import load_heldout

    try:
        hs = load_heldout(heldout)
    except (OSError, ValueError, KeyError, TypeError):
        return None
    robot = robot_of_env_id(env_id)
    env_default = registry.robot(robot).env_class().keywords()["desired_force"] if robot else math.nan
    default = float(hs.env_kwargs.get("desired_force", env_default))
    return {str(sc.get("name")): float(sc.get("desired_force", default)) for sc in hs.scenarios}


def _timing(env_id: str, env_kwargs: Mapping[str, Any]) -> tuple[float, float]:
    """The env's own ``agent_dt`` and ``episode_length`` (an ``agent_dt`` past the episode is clipped to it)."""
    from agents.envs import env_properties

    props = env_properties(env_id, env_kwargs)
    return props["agent_dt"], props["episode_length"]


def find_runs(root: str | Path) -> dict[str, list[RunCurve]]:
    """Every finished run under ``root`` (``ROOT/NAME/seedS``), grouped by config name, seeds sorted."""
    root = Path(root)
    if not root.is_dir():
        raise ConfigError(f"--runs {root}: no such directory (tt-curves train writes ROOT/NAME/seedS)")
    _desired_forces_of_set.cache_clear()
    groups: dict[str, list[RunCurve]] = {}
    for summary in sorted(root.glob("*/seed*/train_summary.json")):
        run = load_run(summary.parent)
        groups.setdefault(run.name, []).append(run)
    if not groups:
        raise ConfigError(f"--runs {root}: no finished run (ROOT/NAME/seedS/train_summary.json)")
    return {k: sorted(v, key=lambda r: r.seed) for k, v in groups.items()}


# ------------------------------------------------------------------------------------------- train ---


def train_seeds(config: Path, seeds: Sequence[int], root: Path, *, sets: Sequence[str] = (),
                quiet: bool = False) -> list[dict[str, Any]]:
    """Train ``config`` once per seed into ``root/NAME/seedS``: skip what is finished, resume what is not."""
    from agents.checkpoints import latest_checkpoint
    from agents.train import train

    summaries = []
    cfgs = [load_config(config, cli_overrides(sets, [], seed=s)) for s in seeds]  # all checked before any runs
    for cfg in cfgs:
        if cfg["eval"] is None:
            raise ConfigError(f"{config}: a learning curve needs eval.heldout (and eval.eval_freq > 0)")
    for seed, cfg in zip(seeds, cfgs, strict=True):
        out = root / cfg["name"] / f"seed{seed}"
        summary_path = out / "train_summary.json"
        if summary_path.is_file():
            done = json.loads(summary_path.read_text())
            if int(done.get("timesteps", 0)) >= cfg["total_timesteps"]:
                print(f"tt-curves: {out} is finished ({done['timesteps']} timesteps); skipped", file=sys.stderr)
                summaries.append(done)
                continue
        resume = latest_checkpoint(out / "checkpoints", verify=True,
                                   need_vecnormalize=cfg["normalize"] is not False) is not None
        summaries.append(train(cfg, out, resume=resume, overwrite=not resume, quiet=quiet))
    return summaries


# ------------------------------------------------------------------------------------------ search ---


def parse_grid(items: Sequence[str]) -> dict[str, list[Any]]:
    """``KEY=v1,v2,...`` (dotted config keys, YAML values) -> ``{key: [values]}``."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key or not values:
            raise ConfigError(f"--grid {item!r}: expected KEY=V1,V2,... (a dotted config key, e.g. "
                              "hyperparameters.learning_rate=3e-4,1e-3)")
        grid[key] = [yaml_load(v) for v in values.split(",")]
    if not grid:
        raise ConfigError("--grid: give at least one KEY=V1,V2,...")
    return grid


def candidate_name(point: Mapping[str, Any]) -> str:
    return "_".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in point.items())


def validation_costs(run_dir: Path, n: int) -> list[float]:
    """The run's final model on ``n`` validation scenarios drawn from its training distribution."""
    from agents.policy import load_trained_policy
    from baselines.runner import rollout
    from tt_envs.wrappers import EnvFactory

    policy = load_trained_policy(run_dir)
    env = EnvFactory(policy.env_id, policy.config["env_kwargs"])()  # with its randomize: the training draw
    costs = []
    try:
        for k in range(n):
            total, info, _ = rollout(env, policy, seed=VALIDATION_SEED + k)
            costs.append(float(info.get("episode_metrics", {}).get("cost", -total)))
    finally:
        env.close()
    return costs


def search(config: Path, grid: Mapping[str, list[Any]], episodes: float, out: Path, *, validation: int = 16,
           jobs: int = 1) -> dict[str, Any]:
    """Train each grid point for ``episodes`` simulated episodes, then score it on validation scenarios."""
    base = load_config(config)
    agent_dt, episode_length = _timing(base["env_id"], base["env_kwargs"])
    timesteps = max(1, round(episodes * episode_length / agent_dt))
    points = [dict(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())]
    cmds, dirs = [], []
    for point in points:
        sets = [f"{k}={json.dumps(v)}" for k, v in point.items()] + ["eval=null"]
        load_config(config, cli_overrides(sets, [], total_timesteps=timesteps))  # every point is valid first
        run = out / base["name"] / candidate_name(point)
        dirs.append(run)
        if (run / "train_summary.json").is_file():
            continue
        cmds.append([sys.executable, "-m", "agents.train", "--config", str(config), "--timesteps", str(timesteps),
                     "--out", str(run), "--overwrite", "--quiet", "--set", *sets])
    _run_parallel(cmds, jobs)
    from tqdm import tqdm

    rows = []
    for point, run in tqdm(list(zip(points, dirs, strict=True)), desc="tt-curves search: validation"):
        costs = validation_costs(run, validation)
        rows.append({"point": point, "run": str(run), "validation_costs": costs,
                     "validation_mean": float(np.mean(costs))})
    best = min(rows, key=lambda r: r["validation_mean"])
    result = {"config": str(config), "name": base["name"], "episodes": episodes, "timesteps": timesteps,
              "validation_scenarios": validation, "validation_seed": VALIDATION_SEED, "grid": dict(grid),
              "candidates": rows, "chosen": best["point"]}
    return result


def _run_parallel(cmds: list[list[str]], jobs: int) -> None:
    running: list[subprocess.Popen] = []
    for cmd in cmds:
        while len(running) >= jobs:
            running[0].wait()
            _check_done(running.pop(0))
        print("tt-curves search: " + " ".join(cmd[2:]), file=sys.stderr)
        running.append(subprocess.Popen(cmd))
    for proc in running:
        proc.wait()
        _check_done(proc)


def _check_done(proc: subprocess.Popen) -> None:
    if proc.returncode != 0:
        raise RuntimeError(f"tt-curves search: {' '.join(map(str, proc.args))} failed with exit code "
                           f"{proc.returncode}")


def _fmt(value: Any) -> str:
    return f"{value:g}" if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)


def search_markdown(results: Sequence[Mapping[str, Any]]) -> str:
    lines = ["# Hyperparameter search of the action-space configs (validation scenarios)", "",
             "Each candidate trained for a short budget, then scored on validation scenarios drawn from the "
             "training distribution (never the held-out set); the lowest mean cost was chosen.", ""]
    for res in results:
        keys = list(res["grid"])
        lines += [f"## {res['name']} ({res['episodes']:g} simulated episodes, {res['validation_scenarios']} "
                  "validation scenarios)", "",
                  "| " + " | ".join(k.rsplit(".", 1)[-1] for k in keys) + " | validation mean cost | chosen |",
                  "|" + "---|" * (len(keys) + 2)]
        for row in sorted(res["candidates"], key=lambda r: r["validation_mean"]):
            mark = "yes" if row["point"] == res["chosen"] else ""
            lines.append("| " + " | ".join(_fmt(row["point"][k]) for k in keys)
                         + f" | {row['validation_mean']:.4g} | {mark} |")
        lines.append("")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------- baselines ---


def compute_baselines(robot: str, headroom_dir: Path) -> dict[str, Any]:
    """Paper HC and TT, and ``tt-headroom``'s tuned constants (both laws), on the robot's held-out set."""
    from agents.heldout import evaluate_gains
    from tt_envs.scenarios import ROBOT_ENV_IDS

    env_id = ROBOT_ENV_IDS[robot]
    cell_path = headroom_dir / "cells" / f"{robot}-stationary.json"
    if not cell_path.is_file():
        raise ConfigError(f"{cell_path} is missing: tt-headroom run --robots {robot} --families stationary "
                          "writes the tuned constants")
    cell = json.loads(cell_path.read_text())
    out: dict[str, Any] = {"robot": robot, "env_id": env_id, "heldout": robot, "floor": cell["floor"],
                           "tuned_source": str(cell_path)}
    for key, law in (("hc", "hybrid"), ("tt", "target_tracking")):
        paper = evaluate_gains(env_id, {"controller": law}, None, robot, seed=0)
        info = cell["laws"][law]
        tuned = evaluate_gains(env_id, {"controller": law, "gain_decades": info["gain_decades"]}, info["gains"],
                               robot, seed=0)
        out[f"paper_{key}"] = paper["mean_cost"]
        out[f"paper_{key}_costs"] = [r["cost"] for r in paper["per_scenario"]]
        out[f"tuned_{key}"] = tuned["mean_cost"]
        out[f"tuned_{key}_costs"] = [r["cost"] for r in tuned["per_scenario"]]
        out[f"tuned_{key}_episodes"] = info.get("episodes_all_attempts", info.get("episodes"))
        out[f"tuned_{key}_gains"] = info["gains"]
    out["best_constant"] = min(out["tuned_hc"], out["tuned_tt"])
    return out


# ------------------------------------------------------------------------------------------ report ---


def first_reach(run: RunCurve, threshold: float) -> float | None:
    """Simulated episodes at the first evaluation with a held-out mean cost <= ``threshold`` (None: never)."""
    for x, c in zip(run.sim_episodes, run.mean_cost, strict=True):
        if c <= threshold:
            return float(x)
    return None


def summarize(name: str, runs: Sequence[RunCurve], base: Mapping[str, Any]) -> dict[str, Any]:
    from agents.stats import bootstrap

    table = np.array([r.final_costs for r in runs])
    lo, hi = bootstrap(table)
    mean = float(table.mean())
    reach_tt = [first_reach(r, base["paper_tt"]) for r in runs]
    reach_best = [first_reach(r, NEAR_BEST * base["best_constant"]) for r in runs]
    untrained = (float(np.mean([r.mean_cost[0] for r in runs])) if all(r.sim_episodes[0] == 0 for r in runs)
                 else None)
    return {
        "name": name, "robot": base["robot"], "mode": _mode(name, base["robot"]), "algorithm": runs[0].algorithm,
        "seeds": [r.seed for r in runs],
        "budget_sim_episodes": max(r.total_timesteps * r.episodes_per_step for r in runs),
        "episodes_to_paper_tt": reach_tt, "episodes_to_near_best": reach_best,
        "untrained_mean": untrained,
        "final_mean": mean, "final_ci95": [lo, hi], "final_per_seed": [r.final_mean for r in runs],
        # The acceptance test of a learned row: below its untrained cost, the interval's upper end too.
        "improved": None if untrained is None else bool(mean < untrained and hi < untrained),
        "final_vs_paper_tt": mean / base["paper_tt"] - 1.0,
        "final_vs_best_constant": mean / base["best_constant"] - 1.0,
        "final_vs_floor": mean / base["floor"] - 1.0,
        "final_safety_episodes": int(sum(sum(r.final_safety) for r in runs)),
        "final_peak_force_ratio": _quantiles([x for r in runs for x in r.final_peak_force_ratio]),
        "final_below_desired_force": int(sum(x < 1.0 for r in runs for x in r.final_peak_force_ratio)),
        "heldout_episodes": int(table.size),
        "safety_terminations": [r.total_safety_terminations for r in runs],
        "training_episodes": [r.total_episodes for r in runs],
        "train_wall_time_s": [r.train_wall_time_s for r in runs],
    }


def _quantiles(values: Sequence[float]) -> dict[str, float] | None:
    """Median, minimum and maximum over the finite values (None: none is finite)."""
    x = np.array([v for v in values if math.isfinite(v)])
    if not x.size:
        return None
    return {"median": float(np.median(x)), "min": float(x.min()), "max": float(x.max())}


def _mode(name: str, robot: str) -> str:
    """The mode of a config name: ``puma_torque_sac`` -> ``torque``."""
    mode = name[len(robot) + 1:] if name.startswith(robot + "_") else name
    return mode[:-len("_sac")] if mode.endswith("_sac") else mode


def _row_order(row: Mapping[str, Any]) -> tuple[int, str, str]:
    mode = row["mode"]
    return (MODE_ORDER.index(mode) if mode in MODE_ORDER else len(MODE_ORDER), mode, row["algorithm"])


def _reach_text(values: Sequence[float | None], budget: float) -> str:
    if all(v is None for v in values):
        return f"not in {budget:.0f}"
    return " / ".join("-" if v is None else f"{v:g}" for v in values)


def report_markdown(rows: Sequence[Mapping[str, Any]], baselines: Mapping[str, Mapping[str, Any]]) -> str:
    lines = ["# Which action space learns best (held-out learning curves)", "",
             "Simulated episodes are agent steps x agent_dt / episode length (15 s each). Untrained: the held-out mean "
             "cost before training (over seeds). Final: the final model's held-out mean cost over scenarios and "
             "seeds, with a 95 % bootstrap interval (scenarios x seeds). Learnt: the final cost and its interval's "
             "upper end both below the untrained cost. \"Episodes to\" a cost: the first held-out evaluation "
             "(and the one before training) at or below it, per seed (\"-\": that seed never did; \"not in N\": no "
             "seed did within the budget). The floor: the lowest cost any controller reached on the set (the "
             "per-scenario tuned constants' mean, `tt-headroom`). Safety terminations: training episodes ended by "
             "the force limit or a diverged simulation, per seed. Peak force: the final model's peak contact normal "
             "force in each held-out episode over that episode's desired force (median [min, max] over scenarios and "
             "seeds, and how many episodes never reached the desired force): well below 1, the agent let go of the "
             "surface; at the force limit (5 by default), it pressed until the protective stop.", ""]
    for robot, base in baselines.items():
        robot_rows = sorted((r for r in rows if r["robot"] == robot), key=_row_order)
        if not robot_rows:  # a study trained in legs: its baselines are in, its runs not yet
            lines += [f"## {robot}", "", "No finished runs yet.", ""]
            continue
        lines += [f"## {robot}", "",
                  f"Baselines on the same held-out set: paper HC {base['paper_hc']:.4f}, paper TT "
                  f"{base['paper_tt']:.4f}, tuned HC {base['tuned_hc']:.4f} ({base['tuned_hc_episodes']} episodes), "
                  f"tuned TT {base['tuned_tt']:.4f} ({base['tuned_tt_episodes']} episodes), floor {base['floor']:.4f}. "
                  f"Best constant {base['best_constant']:.4f}; within 5 %: {NEAR_BEST * base['best_constant']:.4f}.",
                  "",
                  "| mode | algorithm | seeds | untrained | final cost [95 % CI] | learnt | episodes to paper TT "
                  "| episodes to within 5 % of best constant | vs paper TT | vs best constant | vs floor "
                  "| held-out peak force / desired (episodes below 1) "
                  "| safety terminations in training (of episodes) | training wall time (min) |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for row in robot_rows:
            safety = " / ".join(f"{s} ({s / max(n, 1):.0%})" for s, n in
                                zip(row["safety_terminations"], row["training_episodes"], strict=True))
            wall = " / ".join(f"{w / 60:.1f}" for w in row["train_wall_time_s"])
            lo, hi = row["final_ci95"]
            failed = f", {row['final_safety_episodes']} of {row['heldout_episodes']} held-out episodes hit the force " \
                     "limit or diverged" if row["final_safety_episodes"] else ""
            per_seed = (" (seeds: " + " / ".join(f"{c:.3g}" for c in row["final_per_seed"]) + ")"
                        if len(row["final_per_seed"]) > 1 else "")
            untrained = "-" if row["untrained_mean"] is None else f"{row['untrained_mean']:.4g}"
            learnt = {None: "-", True: "yes", False: "no"}[row.get("improved")]
            q = row.get("final_peak_force_ratio")
            peak = "-" if q is None else (f"{q['median']:.2g} [{q['min']:.2g}, {q['max']:.2g}] "
                                          f"({row['final_below_desired_force']} of {row['heldout_episodes']})")
            lines.append(f"| {row['mode']} | {row['algorithm']} | {len(row['seeds'])} | {untrained} "
                         f"| {row['final_mean']:.4g} [{lo:.4g}, {hi:.4g}]{per_seed}{failed} | {learnt} "
                         f"| {_reach_text(row['episodes_to_paper_tt'], row['budget_sim_episodes'])} "
                         f"| {_reach_text(row['episodes_to_near_best'], row['budget_sim_episodes'])} "
                         f"| {100 * row['final_vs_paper_tt']:+.1f} % | {100 * row['final_vs_best_constant']:+.1f} % "
                         f"| {100 * row['final_vs_floor']:+.1f} % | {peak} | {safety} | {wall} |")
        lines.append("")
    return "\n".join(lines)


def plot(path: Path, robot: str, groups: Mapping[str, Sequence[RunCurve]], base: Mapping[str, Any]) -> None:
    """One robot's figure: held-out cost against simulated episodes (top) and training wall time (bottom),
    every mode in its colour, PPO solid and SAC dashed: the mean over seeds, a band from the best to the
    worst seed, the baselines as horizontal lines."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(12.5, 10.5), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    names = [n for n in groups if groups[n][0].env_id == base["env_id"]]
    # One colour per mode on every robot (the study's modes first, in their order).
    order = [*MODE_ORDER, *sorted({_mode(n, robot) for n in names} - set(MODE_ORDER))]
    for i, (xkey, xlabel) in enumerate((("sim_episodes", "simulated episodes (15 s each)"),
                                        ("train_wall_s", "training wall time (s)"))):
        ax = axes[i, 0]
        for name in sorted(names, key=lambda n: (order.index(_mode(n, robot)), groups[n][0].algorithm)):
            runs = groups[name]
            mode, algo = _mode(name, robot), runs[0].algorithm
            n = min(len(r.mean_cost) for r in runs)
            y = np.array([r.mean_cost[:n] for r in runs])
            x = np.nanmean(np.array([getattr(r, xkey)[:n] for r in runs]), axis=0)
            c = colors[order.index(mode) % len(colors)]
            ax.plot(x, y.mean(axis=0), marker="o", ms=3, ls=ALGORITHM_STYLE.get(algo, ":"), color=c,
                    label=f"{mode} {algo} ({len(runs)} seed{'s' if len(runs) > 1 else ''})")
            if len(runs) > 1:
                ax.fill_between(x, y.min(axis=0), y.max(axis=0), color=c, alpha=0.12, lw=0)
        for key, (label, style) in BASELINE_LINES.items():
            ax.axhline(base[key], color="0.65" if key == "floor" else "0.25", ls=style, lw=1.2,
                       label=label if i == 0 else None)
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("held-out mean cost")
        ax.grid(True, which="both", alpha=0.3)
        if i == 0:
            ax.set_title(f"{robot}: held-out cost while learning (PPO solid, SAC dashed; mean, band: best to "
                         "worst seed)", fontsize=10)
            # Outside the axes, right of the top panel: inside, it hid the curves at the top of the scale.
            # Long handles, so that SAC's dashes show between the markers.
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                      handlelength=4.0)
        else:
            ax.set_title(f"{robot}: against training wall time (two runs shared the 2 cores)", fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def report(runs_root: Path, baselines_path: Path, out: Path) -> dict[str, Any]:
    if not baselines_path.is_file():
        raise ConfigError(f"--baselines {baselines_path}: no such file (tt-curves baselines writes it)")
    baselines = {b["robot"]: b for b in json.loads(baselines_path.read_text())["robots"]}
    groups = find_runs(runs_root)
    rows = []
    for name, runs in sorted(groups.items()):
        robot = next((r for r, b in baselines.items() if b["env_id"] == runs[0].env_id), None)
        if robot is None:
            raise ConfigError(f"{runs[0].run}: {runs[0].env_id} has no baselines in {baselines_path}")
        if runs[0].heldout != baselines[robot]["heldout"]:
            raise ConfigError(f"{runs[0].run}: evaluated on {runs[0].heldout!r}, the baselines on "
                              f"{baselines[robot]['heldout']!r}")
        rows.append(summarize(name, runs, baselines[robot]))
    out.mkdir(parents=True, exist_ok=True)
    result = {"baselines": baselines, "rows": rows,
              "runs": {name: [asdict(r) for r in runs] for name, runs in sorted(groups.items())}}
    atomic_write_json(out / "curves.json", result)
    atomic_write_text(out / "curves.md", report_markdown(rows, baselines))
    for robot, base in baselines.items():
        if any(runs[0].env_id == base["env_id"] for runs in groups.values()):
            plot(out / f"curves_{robot}.png", robot, groups, base)
        else:  # no runs for this robot (yet): no figure, not an older run's
            (out / f"curves_{robot}.png").unlink(missing_ok=True)
    return result


# --------------------------------------------------------------------------------------------- CLI ---


def build_parser() -> argparse.ArgumentParser:
    p = OneLineArgumentParser(prog="tt-curves", description=__doc__.split("\n")[0],
                              formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train a config for several seeds (resumable)")
    t.add_argument("--config", type=Path, required=True)
    t.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    t.add_argument("--root", type=Path, default=DEFAULT_ROOT)
    t.add_argument("--set", nargs="+", action="extend", default=[], metavar="KEY=VALUE", dest="sets")
    t.add_argument("--quiet", action="store_true")
    s = sub.add_parser("search", help="a grid of hyperparameters, scored on validation scenarios")
    s.add_argument("--config", type=Path, required=True, nargs="+")
    s.add_argument("--grid", nargs="+", required=True, metavar="KEY=V1,V2")
    s.add_argument("--episodes", type=float, required=True, help="simulated episodes per candidate")
    s.add_argument("--validation", type=positive_int, default=16, help="validation scenarios per candidate")
    s.add_argument("--jobs", type=positive_int, default=1, help="candidates trained at once")
    s.add_argument("--out", type=Path, default=Path("runs/action-spaces-search"))
    s.add_argument("--results", type=Path, default=DEFAULT_RESULTS, help="folder of search.json and search.md")
    b = sub.add_parser("baselines", help="paper and tuned constants on the held-out sets")
    b.add_argument("--robot", nargs="+", required=True)
    b.add_argument("--headroom", type=Path, default=Path("results/headroom"))
    b.add_argument("--out", type=Path, default=DEFAULT_RESULTS / "baselines.json")
    r = sub.add_parser("report", help="curves.json, curves.md and curves_ROBOT.png from finished runs (no "
                                      "simulation)")
    r.add_argument("--runs", type=Path, default=DEFAULT_ROOT)
    r.add_argument("--baselines", type=Path, default=DEFAULT_RESULTS / "baselines.json")
    r.add_argument("--out", type=Path, default=DEFAULT_RESULTS)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "train":
            check_output_dir(args.root)
            train_seeds(args.config, args.seeds, args.root, sets=args.sets, quiet=args.quiet)
        elif args.command == "search":
            if not args.episodes > 0:
                raise ConfigError(f"--episodes={args.episodes!r} must be > 0")
            check_output_dir(args.out)
            check_output_dir(args.results)
            grid = parse_grid(args.grid)
            results_path = args.results / "search.json"
            args.results.mkdir(parents=True, exist_ok=True)
            for config in args.config:
                res = search(config, grid, args.episodes, args.out, validation=args.validation, jobs=args.jobs)
                print(f"tt-curves search: {res['name']}: chose {res['chosen']}")
                # Read what is there only now: another search (another config) may have written since.
                earlier = json.loads(results_path.read_text())["searches"] if results_path.is_file() else []
                earlier = [e for e in earlier if e["name"] != res["name"]] + [res]
                atomic_write_json(results_path, {"searches": earlier})
                atomic_write_text(args.results / "search.md", search_markdown(earlier))
        elif args.command == "baselines":
            from tt_envs.scenarios import ROBOT_ENV_IDS

            bad = [r for r in args.robot if r not in ROBOT_ENV_IDS]
            if bad:
                raise ConfigError(f"--robot {bad}: not a robot; choose from {sorted(ROBOT_ENV_IDS)}")
            check_output_dir(args.out.parent)
            robots = [compute_baselines(r, args.headroom) for r in args.robot]
            args.out.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_json(args.out, {"robots": robots})
            for b in robots:
                print(f"tt-curves baselines: {b['robot']}: paper HC {b['paper_hc']:.4f}, paper TT {b['paper_tt']:.4f},"
                      f" tuned HC {b['tuned_hc']:.4f}, tuned TT {b['tuned_tt']:.4f}")
        else:
            check_output_dir(args.out)
            res = report(args.runs, args.baselines, args.out)
            print(f"tt-curves report: {len(res['rows'])} configs -> {args.out}: curves.json, curves.md, "
                  "curves_ROBOT.png")
    except (ConfigError, OutputDirError) as exc:
        return fail("tt-curves", exc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
