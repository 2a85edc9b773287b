"""Held-out evaluation of any policy with SB3's ``predict``, and a small comparison CLI.

``evaluate_heldout`` runs every scenario of a held-out set once (``ScenarioCycle`` pins each
episode's scenario; episode ``i`` is reset with seed ``seed + i``, so every policy sees the same
sensor-noise draws) and returns the per-scenario costs (``cost`` = -return = combined error +
penalties) with their mean and spread. ``tt-train`` uses it for ``train_summary.json``.

    python -m agents.heldout --robot puma --config configs/train/puma_gains.yaml \\
        --policy runs/puma_gains --gains runs/tuned/puma.yaml

compares the paper's gains (zero action in gains mode: the nominal controller), a trained policy
and a tuned gains file on the held-out set. The formal comparison (HC, reports, plots) is
``tt-eval --suite heldout-ROBOT``; this is the quick check the training runs report.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import load_heldout_set
from agents.envs import heldout_env_kwargs, without_randomize
from baselines.policies import NominalPolicy
from baselines.runner import rollout
from tt_envs.wrappers import EnvFactory


def evaluate_heldout(policy: Any, env_id: str, env_kwargs: Mapping[str, Any], scenarios: list[dict[str, Any]],
                     *, seed: int = 0) -> dict[str, Any]:
    """Roll ``policy`` (or ``None``: the zero action) out once on every scenario.

    Returns ``{"mean_cost", "std_cost", "median_cost", "max_cost", "n_scenarios", "n_diverged",
    "n_force_limit", "success_rate", "per_scenario": [{"name", "cost", "combined_error", "penalty", "remaining_cost",
    "success", "overforce_time", "max_normal_force", ...}]}`` (success and the over-force time: the env pages'
    *Success*).
    """
    env = EnvFactory(env_id, dict(env_kwargs), scenarios)()
    if policy is None:
        policy = NominalPolicy(env.action_space)
    rows = []
    try:
        for i in range(len(scenarios)):
            total, info, steps = rollout(env, policy, seed=seed + i)  # ScenarioCycle pins scenario i
            m = info.get("episode_metrics", {})
            rows.append({
                "name": info.get("scenario_name", scenarios[i].get("name", str(i))),
                "cost": float(m.get("cost", -total)),
                "return": total,
                "combined_error": float(m.get("combined_error", math.nan)),
                "penalty": float(m.get("penalty", 0.0)),
                "remaining_cost": float(m.get("remaining_cost", 0.0)),
                "diverged": bool(m.get("diverged", info.get("diverged", False))),
                "force_limit_exceeded": bool(m.get("force_limit_exceeded", False)),
                "success": bool(m.get("success", False)),
                "overforce_time": float(m.get("overforce_time", math.nan)),
                "max_normal_force": float(m.get("max_normal_force", math.nan)),
                "agent_steps": steps,
            })
    finally:
        env.close()
    costs = np.array([r["cost"] for r in rows])
    return {
        "mean_cost": float(costs.mean()), "std_cost": float(costs.std()), "median_cost": float(np.median(costs)),
        "max_cost": float(costs.max()), "n_scenarios": len(rows),
        "n_diverged": sum(r["diverged"] for r in rows), "n_force_limit": sum(r["force_limit_exceeded"] for r in rows),
        "success_rate": float(np.mean([r["success"] for r in rows])),
        "per_scenario": rows,
    }


def evaluate_trained(policy: Any, heldout: str, *, seed: int = 0) -> dict[str, Any]:
    """A :class:`agents.policy.TrainedPolicy` on a held-out set (robot name or path)."""
    hs = load_heldout_set(heldout, policy.env_id)
    kw = heldout_env_kwargs(policy.env_id, policy.config["env_kwargs"], hs.env_kwargs)
    return evaluate_heldout(policy, policy.env_id, kw, hs.scenarios, seed=seed)


def evaluate_gains(env_id: str, env_kwargs: Mapping[str, Any], gains: Mapping[str, float] | None, heldout: str,
                   *, seed: int = 0) -> dict[str, Any]:
    """Constant gains (``None``: the nominal ones) on a held-out set, in gains mode with a zero action."""
    hs = load_heldout_set(heldout, env_id)
    kw = {**without_randomize(env_kwargs), "action_mode": "gains"}
    if gains is not None:
        kw["gains"] = dict(gains)
    kw = heldout_env_kwargs(env_id, kw, hs.env_kwargs)
    return evaluate_heldout(None, env_id, kw, hs.scenarios, seed=seed)


def main(argv: list[str] | None = None) -> int:
    from agents.config import ConfigError, load_config
    from tt_envs.scenarios import ROBOT_ENV_IDS

    p = argparse.ArgumentParser(prog="python -m agents.heldout", description=__doc__.split("\n")[0])
    p.add_argument("--robot", required=True, choices=sorted(ROBOT_ENV_IDS))
    p.add_argument("--heldout", default=None, help="held-out set (robot name or YAML path; default: --robot)")
    p.add_argument("--config", type=Path, default=None,
                   help="training config whose env_kwargs the paper-gains run uses (controller, force_limit, ...)")
    p.add_argument("--policy", action="append", default=[], help="tt-train run dir (repeatable)")
    p.add_argument("--gains", action="append", default=[], help="tt-tune gains YAML (repeatable)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="write the results as JSON")
    args = p.parse_args(argv)
    heldout = args.heldout or args.robot
    env_id = ROBOT_ENV_IDS[args.robot]
    try:
        base_kwargs = load_config(args.config)["env_kwargs"] if args.config else {"controller": "target_tracking"}
    except ConfigError as exc:
        print(f"agents.heldout: {exc}", file=sys.stderr)
        return 2
    results: dict[str, Any] = {"paper_tt": evaluate_gains(env_id, base_kwargs, None, heldout, seed=args.seed)}
    for path in args.gains:
        from agents.gains import load_gains

        try:
            g = load_gains(path)
        except ConfigError as exc:
            print(f"agents.heldout: {exc}", file=sys.stderr)
            return 2
        results[f"tuned:{path}"] = evaluate_gains(g["env_id"], g["env_kwargs"], g["gains"], heldout, seed=args.seed)
    for path in args.policy:
        from agents.policy import load_trained_policy

        results[f"trained:{path}"] = evaluate_trained(load_trained_policy(path), heldout, seed=args.seed)
    ref = results["paper_tt"]["mean_cost"]
    print(f"held-out set {heldout!r} ({results['paper_tt']['n_scenarios']} scenarios)")
    print(f"{'method':<50} {'mean cost':>10} {'std':>9} {'max':>9} {'vs paper':>9} {'div':>4}")
    for name, r in results.items():
        print(f"{name:<50} {r['mean_cost']:>10.4f} {r['std_cost']:>9.4f} {r['max_cost']:>9.4f} "
              f"{100 * (r['mean_cost'] / ref - 1):>8.1f}% {r['n_diverged']:>4}")
    if args.out:
        from baselines.io import atomic_write_json

        atomic_write_json(args.out, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
