"""Evaluate trained gain-scheduling agents against the best constant of their headroom cell, and fill
the map's ``agent`` column.

    python scripts/schedule_agents.py --cell puma-stiffness_patches --runs models/puma_stiffness_patches_schedule/seed*

(``make eval`` runs it for every ``models/*_schedule``; the script is :func:`main` with the repository's
``results/headroom`` as the default ``--map``.)

For each run (a ``tt-train`` run of ``configs/train/ROBOT_FAMILY_schedule.yaml``, one seed each): the
final model on every scenario of the cell's held-out set (``agents.heldout.evaluate_heldout``, the
seeding ``tt-eval`` uses). Against the best constant's cost on the same episodes (the config's ``a =
0``, checked equal to the cell's ``laws[LAW].heldout_costs``; where the map has been re-tuned since the
config was written, the map's current constant, run at the agent's ``agent_dt``): the mean cost
with a 95 % bootstrap interval over scenarios and seeds (10 000
resamples of the scenario x seed table), the mean relative improvement with its interval, and
per-scenario wins. A figure of the median scenario (by the agent's improvement): the scheduled gains
against time beside the scenario's state at the tool (the feature of the family, or the pose) and the
force, desired dashed.

Writes ``results/headroom/agents/ROBOT-FAMILY.{json,md,png}`` and sets the cell's ``agent`` (mean over
seeds and all held-out scenarios) and ``agent_first`` (its first N), then rewrites the map.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from agents.stats import bootstrap

#: Where the map is unless ``--map`` says otherwise (relative to the working directory, as ``tt-headroom``'s).
DEFAULT_MAP = Path("results/headroom")
#: A held-out cost at or above this is an early end (its penalty alone is thousands); below, a finished episode.
EARLY_END_COST = 50.0


def trace(policy, env_id: str, env_kwargs: dict, scenario: dict, seed: int) -> dict[str, np.ndarray]:
    """One episode of the policy: per agent step the gains, the privileged state; the physics log and
    what ``baselines.plots.shade_features`` needs of the env (``meta``)."""
    import gymnasium as gym

    env = gym.make(env_id, **env_kwargs)
    obs, _ = env.reset(seed=seed, options={"scenario": {k: v for k, v in scenario.items() if k != "name"}})
    t, gains, state = [], [], []
    while True:
        action, _ = policy.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        t.append(info["time"])
        gains.append([info["gains"][g] for g in env.unwrapped.action_gains])
        state.append(env.unwrapped.privileged_state())
        if term or trunc:
            break
    base = env.unwrapped
    meta = {"force_axis": int(np.argmax(np.abs(base.desired_force))), "trajectory_axis": int(base.trajectory.axis),
            "path_origin": float(base.trajectory.base[base.trajectory.axis]), "scenario": scenario}
    out = {"t": np.array(t), "gains": np.array(gains), "names": list(base.action_gains),
           "nominal": base.nominal_gains, "state": state, "log": base.episode_log(), "meta": meta}
    env.close()
    return out


def plot(path: Path, title: str, tr: dict, feature_key: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from baselines.plots import save_figure, shade_features

    fig, axes = plt.subplots(3, 1, figsize=(8.0, 8.5), sharex=True)
    for j, name in enumerate(tr["names"]):
        axes[0].plot(tr["t"], np.log10(tr["gains"][:, j] / tr["nominal"][name]), lw=1.0, label=name)
    axes[0].set_ylabel("log10(K / K_best)")
    axes[0].legend(fontsize=8, ncol=len(tr["names"]))
    feat = np.array([s[feature_key] for s in tr["state"]])
    axes[1].plot(tr["t"], feat, "k-", lw=1.0)
    axes[1].set_ylabel(f"{feature_key} at the tool")
    log = tr["log"]
    meta = tr["meta"]
    fa = meta["force_axis"]
    axes[2].plot(log["t"], log["f"][:, fa], "b-", lw=0.8, label="actual")
    axes[2].plot(log["t"], log["f_des"][:, fa], "k--", lw=1.2, label="desired")
    axes[2].set_ylabel("normal force (N)")
    axes[2].set_xlabel("t (s)")
    axes[2].legend(fontsize=8)
    shade_features(axes, log, meta)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


def main(argv: list[str] | None = None, *, default_map: Path = DEFAULT_MAP,
         source: str = "python -m studies.schedule") -> None:
    """The command line; ``source`` names the command in the cell's ``agent_source``."""
    from agents.envs import heldout_env_kwargs
    from agents.heldout import evaluate_heldout
    from agents.policy import load_trained_policy
    from baselines.io import atomic_write_json, atomic_write_text
    from studies.headroom.report import write_map
    from tt_envs.families import FAMILIES
    from tt_envs.scenarios import heldout_name, load_heldout

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cell", required=True, help="ROBOT-FAMILY")
    ap.add_argument("--runs", nargs="+", type=Path, required=True)
    ap.add_argument("--map", type=Path, default=default_map)
    args = ap.parse_args(argv)
    cell_path = args.map / "cells" / f"{args.cell}.json"
    cell = json.loads(cell_path.read_text())
    robot, family, law = cell["robot"], cell["family"], cell["best_constant_law"]
    cell_const = np.array(cell["laws"][law]["heldout_costs"])
    hs = load_heldout(heldout_name(robot, family))
    policies = [load_trained_policy(run) for run in args.runs]

    def env_kwargs(policy) -> dict:
        return heldout_env_kwargs(policy.env_id, policy.config["env_kwargs"], hs.env_kwargs)

    # The agent's centre: the config's zero action, the cell's best constant as the config writes its gains
    # (6 significant digits), on the same held-out episodes (the agent's own agent_dt and seeding).
    kw0 = env_kwargs(policies[0])
    zero = evaluate_heldout(None, policies[0].env_id, kw0, hs.scenarios)
    centre = np.array([r["cost"] for r in zero["per_scenario"]])
    # An episode that ends at the force limit ends with its agent step: at 50 ms steps sooner than in the
    # map's one-step-per-episode runs, so its cost differs; those are compared on whether they ended early.
    clean = (cell_const < EARLY_END_COST) & (centre < EARLY_END_COST)
    zero_diff = float(np.abs(centre - cell_const)[clean].max(initial=0.0))
    centre_is_cell = (zero_diff <= 1e-3 * max(1.0, float(cell_const[clean].max(initial=0.0)))
                      and np.array_equal(cell_const >= EARLY_END_COST, centre >= EARLY_END_COST)
                      and kw0.get("controller") == law)
    if centre_is_cell:
        const = centre
    else:
        # The map was re-tuned after the agent's config was written from it (a cost rule changed): the
        # agent is compared with the map's current constant, run the way the agent runs (its agent_dt).
        kw = {**kw0, "controller": law, "gains": cell["laws"][law]["gains"]}
        const = np.array([r["cost"] for r in evaluate_heldout(None, policies[0].env_id, kw, hs.scenarios)
                          ["per_scenario"]])
        print(f"{args.cell}: the agent's centre ({kw0.get('controller')}, its config's gains) is not the map's "
              f"best constant now ({law}); comparing with the map's constant", flush=True)
    names = [s["name"] for s in hs.scenarios]
    seeds, table, per_run = [], [], []
    for run, policy in zip(args.runs, policies, strict=True):
        res = evaluate_heldout(policy, policy.env_id, env_kwargs(policy), hs.scenarios)
        costs = np.array([r["cost"] for r in res["per_scenario"]])
        assert [r["name"] for r in res["per_scenario"]] == names
        table.append(costs)
        seeds.append(int(policy.config.get("seed", 0)))
        summary = json.loads((Path(run) / "train_summary.json").read_text())
        per_run.append({"run": str(run), "seed": seeds[-1], "mean_cost": float(costs.mean()),
                        "wins": int((costs < const).sum()), "n_scenarios": len(costs),
                        "n_penalised": int(res["n_diverged"] + res.get("n_force_limit", 0)),
                        "timesteps": summary["timesteps"], "episodes": summary["episodes"],
                        "wall_time_s": summary["wall_time_s"], "costs": costs.tolist()})
    table = np.array(table)
    rel = (table - const[None, :]) / const[None, :]
    first = int(cell["first"])
    lo, hi = bootstrap(table)
    rlo, rhi = bootstrap(rel)
    out = {
        "cell": args.cell, "robot": robot, "family": family, "law": law, "seeds": seeds,
        "best_constant": float(const.mean()), "best_constant_costs": const.tolist(),
        "agent_mean": float(table.mean()), "agent_ci95": [lo, hi],
        "relative_change_mean": float(rel.mean()), "relative_change_ci95": [rlo, rhi],
        "agent_first": float(table[:, :first].mean()), "best_constant_first": float(const[:first].mean()),
        "headroom": cell["headroom"], "oracle_schedule": cell["oracle_schedule"],
        "wins_per_seed": [r["wins"] for r in per_run], "n_scenarios": len(names),
        "cell_best_constant": float(cell_const.mean()), "zero_action_max_abs_diff_to_cell": zero_diff,
        "centre_is_cell_constant": bool(centre_is_cell), "centre_law": kw0.get("controller"),
        "centre_costs": centre.tolist(), "centre_mean": float(centre.mean()),
        "runs": per_run,
    }
    dest = args.map / "agents"
    dest.mkdir(parents=True, exist_ok=True)
    atomic_write_json(dest / f"{args.cell}.json", out)
    lines = [f"# Scheduling agent, {args.cell} ({law})", "",
             f"Held-out set {heldout_name(robot, family)} ({len(names)} scenarios), seeds {seeds}. Cost = -return.", "",
             "| | mean cost | 95 % interval | vs best constant | wins |", "|---|---|---|---|---|",
             f"| best constant | {const.mean():.4f} | | | |",
             *([] if centre_is_cell else [
                 f"| the agent's centre ({kw0.get('controller')}, the map's constant before it was re-tuned) | "
                 f"{centre.mean():.4f} | | {100 * (centre.mean() - const.mean()) / const.mean():+.1f} % | |"]),
             f"| agent (all seeds) | {table.mean():.4f} | [{lo:.4f}, {hi:.4f}] | {100 * rel.mean():+.1f} % "
             f"[{100 * rlo:+.1f}, {100 * rhi:+.1f}] | {sum(out['wins_per_seed'])}/{table.size} |"]
    for r in per_run:
        change = 100 * (r["mean_cost"] - const.mean()) / const.mean()
        lines.append(f"| seed {r['seed']} | {r['mean_cost']:.4f} | | {change:+.1f} % | "
                     f"{r['wins']}/{r['n_scenarios']} |")
    lines += ["", f"Headroom of the cell (schedule oracle, first {first} scenarios): "
              f"{100 * cell['headroom']:.1f} %.", ""]
    atomic_write_text(dest / f"{args.cell}.md", "\n".join(lines))
    # The median scenario by the agent's mean relative change, traced with the first run.
    med = int(np.argsort(rel.mean(axis=0))[len(names) // 2])
    tr = trace(policies[0], policies[0].env_id, env_kwargs(policies[0]), hs.scenarios[med], seed=med)
    plot(dest / f"{args.cell}.png", f"{args.cell}: gains, median scenario {names[med]} "
         f"(agent {table[0, med]:.3f} vs constant {const[med]:.3f})", tr, FAMILIES[family].feature)
    cell["agent"] = float(table.mean())
    cell["agent_first"] = float(table[:, :first].mean())
    cell["agent_source"] = (f"{source}: {len(args.runs)} seed(s), "
                            f"results/headroom/agents/{args.cell}.json")
    atomic_write_json(cell_path, cell)
    write_map(args.map)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
