"""Write the held-out scenario sets ``configs/heldout/ROBOT.yaml`` (run once; the files are committed).

Each set is ``N`` scenarios drawn from the robot's default randomisation (``randomize=True``, the
ranges training uses) with a seed no training or tuning run uses, rounded to 4 significant digits
and written out value by value, so the set does not change when the ranges or the RNG do.

    python scripts/make_heldout.py [--n 20] [--seed 771177]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym

import tt_envs  # noqa: F401
from tt_envs.scenarios import HELDOUT_DIR, PARAMETERS, ROBOT_ENV_IDS

#: Episode length of the held-out episodes: the env's default (the paper experiments' length).
EPISODE_LENGTH = {"planar": 15.0, "puma": 15.0, "stewart": 12.0}


def _round(v: float) -> float:
    return float(f"{v:.4g}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--seed", type=int, default=771177)
    ap.add_argument("--out", type=Path, default=HELDOUT_DIR)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for robot, env_id in ROBOT_ENV_IDS.items():
        env = gym.make(env_id, randomize=True, episode_length=EPISODE_LENGTH[robot])
        lines = [
            f"# Held-out scenarios for {env_id}: never used for training or tuning (those draw with randomize=True).",
            f"# {args.n} draws from the env's default randomisation ranges (tt_envs/scenarios.py), "
            f"seed {args.seed},",
            "# rounded to 4 significant digits; written by scripts/make_heldout.py. Units: " +
            ", ".join(f"{k} {u}" for k, u in PARAMETERS.items()) + ".",
            f"heldout: {robot}",
            f"env_id: {env_id}",
            f"seed: {args.seed}",
            "env_kwargs:",
            f"  episode_length: {EPISODE_LENGTH[robot]}",
            "scenarios:",
        ]
        for i in range(args.n):
            _, info = env.reset(seed=args.seed + i)
            sc = {k: _round(v) for k, v in info["scenario"].items()}
            lines.append(f"  - {{name: {robot}-h{i:02d}, " + ", ".join(f"{k}: {v}" for k, v in sc.items()) + "}")
        (args.out / f"{robot}.yaml").write_text("\n".join(lines) + "\n")
        env.close()
        print(f"wrote {args.out / (robot + '.yaml')}")


if __name__ == "__main__":
    main()
