"""Write the gain-scheduling agents' training configs ``configs/train/ROBOT_FAMILY_schedule.yaml``
from the headroom map's cells (``results/headroom/cells/ROBOT-FAMILY.json``); run once per map, the
configs are committed.

Each config centres the agent's action on the cell's best constant: the env's ``gains`` keyword is
that constant (tuned on training scenarios only, ``tt-headroom run``; its law is the cell's), so the
action ``a = 0`` is the best constant and the agent learns a schedule *around* it, within
``gain_decades`` on the log scale, every ``agent_dt``, slew-limited by ``gain_rate_limit``. The
observation adds the ``adapt`` block (filtered force error and rate, tracking error, secant
stiffness estimate, contact) and its last ``obs_history`` agent steps (a frame stack of the block:
a short memory at no cost in the policy class; sb3-contrib's recurrent PPO was considered and not
used, because the stack already carries the few hundred milliseconds a patch or a burst lasts and
RecurrentPPO trains several times slower per step on this 2-core machine).

    python scripts/make_schedule_configs.py --cells puma-stiffness_patches puma-force_bursts [--timesteps N]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import yaml

from tt_envs.scenarios import ROBOT_ENV_IDS, heldout_name

ROOT = Path(__file__).resolve().parents[1]

HEADER = """\
# {robot}, {family}: a gain-scheduling agent (PPO) that sets the {law} gains every {agent_dt:g} s.
# Written by scripts/make_schedule_configs.py from results/headroom/cells/{cell}.json (see its
# docstring). The env's `gains` are the cell's best constant (tuned by tt-headroom on training
# scenarios, {budget} episodes per law; never on the held-out set), so the action a = 0 is that
# constant and K = K_best * 10**(a * gain_decades): the agent can only add a schedule around it.
# Why these settings: gain_decades {decades:g} (the schedule oracle's slopes stayed within it);
# gain_rate_limit {rate:g} decades/s ({step:g} decade per agent step) so that the gains cannot chatter
# at the agent rate; agent_dt {agent_dt:g} s ({steps} decisions per episode): fast enough for a patch
# crossing or a burst (a few hundred ms), slow enough that one decision's effect shows in its reward;
# adaptation_obs with obs_history {hist} (a frame stack of the adapt block, {hist} x {agent_dt:g} s of
# memory); gamma {gamma:g} (a ~{horizon:g} s horizon: the force loop's settling time); log_std_init
# {log_std:g} (std {std:.2f} in action units = {std_dec:.2f} decades of exploration: larger noise alone
# costs more than a schedule can win); VecNormalize on observations (SI quantities of very different
# scales) and rewards; reward_cap 20 (training only, per simulated second) bounds a stop's charge at 20 per
# second it cut off: a rare stop does not swamp the reward statistics, and stopping stays dearer than
# finishing (the models in models/ were trained with 0.4's reward_floor -20). Settings were chosen
# before training, from the oracle's time scales, not on
# the held-out set, which is only evaluated (a learning curve; model.zip is the final model).
# Budget: {timesteps} agent steps = {episodes} episodes (the limit is 30 min here).
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", nargs="+", required=True, help="ROBOT-FAMILY cells of the map")
    ap.add_argument("--map", type=Path, default=ROOT / "results" / "headroom")
    ap.add_argument("--out", type=Path, default=ROOT / "configs" / "train")
    ap.add_argument("--timesteps", type=int, default=600_000)
    ap.add_argument("--agent-dt", type=float, default=0.05)
    ap.add_argument("--gain-decades", type=float, default=1.0)
    ap.add_argument("--gain-rate-limit", type=float, default=4.0)
    ap.add_argument("--obs-history", type=int, default=4)
    args = ap.parse_args()
    for cell in args.cells:
        doc = json.loads((args.map / "cells" / f"{cell}.json").read_text())
        robot, family, law = doc["robot"], doc["family"], doc["best_constant_law"]
        best = doc["laws"][law]
        episode_length = {"stewart": 12.0}.get(robot, 15.0)
        steps = int(round(episode_length / args.agent_dt))
        gamma, log_std = 0.95, -1.5
        std = 2.718281828 ** log_std
        cfg = {
            "name": f"{robot}_{family}_schedule",
            "env_id": ROBOT_ENV_IDS[robot],
            "env_kwargs": {
                "controller": law,
                "gains": {k: float(f"{v:.6g}") for k, v in best["gains"].items()},
                "action_mode": "gains", "gain_decades": args.gain_decades, "agent_dt": args.agent_dt,
                "gain_rate_limit": args.gain_rate_limit, "adaptation_obs": True, "obs_history": args.obs_history,
                "episode_length": episode_length, "randomize": True if family == "stationary" else family,
            },
            "algorithm": "PPO", "policy": "MlpPolicy",
            "hyperparameters": {"learning_rate": 3.0e-4, "n_steps": 1024, "batch_size": 256, "n_epochs": 10,
                                "gamma": gamma, "gae_lambda": 0.9, "clip_range": 0.2, "ent_coef": 0.0},
            "policy_kwargs": {"net_arch": [64, 64], "log_std_init": log_std},
            "total_timesteps": args.timesteps, "n_envs": 2, "seed": 0,
            "normalize": {"norm_obs": True, "norm_reward": True},
            "eval": {"heldout": heldout_name(robot, family), "eval_freq": max(args.timesteps // 4, 1)},
            "checkpoint_freq": max(args.timesteps // 6, 1), "reward_cap": 20.0,
        }
        header = HEADER.format(robot=robot, family=family, law=law, agent_dt=args.agent_dt, cell=cell,
                               budget=best["episodes"], decades=args.gain_decades, rate=args.gain_rate_limit,
                               step=args.gain_rate_limit * args.agent_dt, steps=steps, hist=args.obs_history,
                               gamma=gamma, horizon=args.agent_dt / (1 - gamma), log_std=log_std, std=std,
                               std_dec=std * args.gain_decades, timesteps=args.timesteps,
                               episodes=args.timesteps // steps)
        path = args.out / f"{robot}_{family}_schedule.yaml"
        path.write_text(header + yaml.safe_dump(cfg, sort_keys=False, default_flow_style=None, width=110))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
