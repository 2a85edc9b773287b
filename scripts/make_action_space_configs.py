"""Write the action-space study's training configs, ``configs/train/ROBOT_MODE.yaml`` (issue: which
action space learns best).

    python scripts/make_action_space_configs.py                 # the configs, from CHOSEN below
    python scripts/make_action_space_configs.py --print-search  # the tt-curves search that chose them

Five modes per robot (PUMA and planar arm), all on today's stationary scenario family
(``randomize: true``), all with the same budget of simulated time, ``BUDGET_EPISODES`` episodes of
15 s (``total_timesteps = BUDGET_EPISODES * 15 s / agent_dt``):

- ``torque``: the motor torques ``a * torque_limit`` plus the env's gravity compensation ``g(q)``
  (``gravity_compensation``, on by default), no inner law;
- ``residual_tt`` / ``residual_hc``: ``a * residual_scale`` on top of the paper's TT / HC law;
- ``gains_step``: the five TT gains ``K0 * 10**a`` every agent step;
- ``gains_episode``: the same gains, once per episode (``agent_dt`` = the episode).

Every per-step mode uses the same agent step (20 ms), observation, PPO settings and network; only
``learning_rate`` and ``log_std_init`` differ, chosen by ``tt-curves search`` on validation scenarios
of the training distribution (``CHOSEN`` below holds what that search picked; the search's table is
``results/action-spaces/search.md``). The held-out set is evaluated only, as a learning curve.
"""

from __future__ import annotations

import argparse
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

BUDGET_EPISODES = 1000
EPISODE_S = 15.0
AGENT_DT = 0.02
EVAL_EVERY_EPISODES = 50
ROBOTS = {"puma": "TargetTrack-PUMA-v0", "planar": "TargetTrack-Planar-v0"}
MODES = ("torque", "residual_tt", "residual_hc", "gains_step", "gains_episode")

#: Simulated episodes each search candidate trains for.
SEARCH_EPISODES = 80
#: The search grid (learning_rate x log_std_init). Torque's is a superset of the others': it gets the
#: widest try (a smaller exploration noise too: 1 unit of action is the whole torque limit). In 0.2 (the
#: termination cost) torque was searched again, first over -3..-1 as before; every point still ended
#: every validation episode early, so the grid went on to -4 and -5 (noise of 0.005-0.02 x the limit).
GRID = {
    "torque": {"learning_rate": [3e-4, 1e-3], "log_std_init": [-5.0, -4.0, -3.0, -2.0, -1.0]},
    "residual_tt": {"learning_rate": [3e-4, 1e-3], "log_std_init": [-2.0, -1.0]},
    "residual_hc": {"learning_rate": [3e-4, 1e-3], "log_std_init": [-2.0, -1.0]},
    "gains_step": {"learning_rate": [3e-4, 1e-3], "log_std_init": [-2.0, -1.0]},
    "gains_episode": {"learning_rate": [3e-4, 1e-3], "log_std_init": [-1.0, -0.5]},
}

#: What ``tt-curves search`` picked on the PUMA's validation scenarios (the planar arm reuses them).
CHOSEN = {
    "torque": {"learning_rate": 3e-4, "log_std_init": -4.0},
    "residual_tt": {"learning_rate": 3e-4, "log_std_init": -2.0},
    "residual_hc": {"learning_rate": 3e-4, "log_std_init": -2.0},
    "gains_step": {"learning_rate": 3e-4, "log_std_init": -2.0},
    "gains_episode": {"learning_rate": 1e-3, "log_std_init": -1.0},
}

WHY = {
    "torque": "the motor torques a * torque_limit plus the env's gravity compensation g(q), no inner law: a = 0 "
              "holds the arm; the agent must learn to track and press from the reward alone.",
    "residual_tt": "a * residual_scale (0.1 x each motor's torque limit) on top of the paper's TT law; a = 0 is "
                   "the paper's TT.",
    "residual_hc": "a * residual_scale (0.1 x each motor's torque limit) on top of the paper's hybrid control "
                   "(HC); a = 0 is the paper's HC.",
    "gains_step": "the five TT gains K = K0 * 10**a (kp, ki, kd, c1, c2; K0 the paper's), set every agent step; "
                  "a = 0 is the paper's TT.",
    "gains_episode": "the five TT gains K = K0 * 10**a, set once per episode from the start observation "
                     "(a contextual bandit); a = 0 is the paper's TT.",
}


def config(robot: str, mode: str, hp: dict[str, float]) -> str:
    episode = mode == "gains_episode"
    dt = EPISODE_S if episode else AGENT_DT
    steps_per_episode = round(EPISODE_S / dt)
    total = BUDGET_EPISODES * steps_per_episode
    every = EVAL_EVERY_EPISODES * steps_per_episode
    controller = "hybrid" if mode == "residual_hc" else "target_tracking"
    action_mode = {"torque": "torque", "residual_tt": "residual", "residual_hc": "residual"}.get(mode, "gains")
    if episode:
        # 10 episodes per worker per update: 50 updates in the budget; gamma 0: one step per episode.
        ppo = (f"{{learning_rate: {hp['learning_rate']:g}, n_steps: 10, batch_size: 20, n_epochs: 10, gamma: 0.0, "
               "gae_lambda: 1.0, clip_range: 0.2, ent_coef: 0.0}")
    else:
        ppo = (f"{{learning_rate: {hp['learning_rate']:g}, n_steps: 512, batch_size: 256, n_epochs: 10, gamma: 0.98, "
               "gae_lambda: 0.95, clip_range: 0.2, ent_coef: 0.0}")
    header = f"""# {robot}, action-space study, mode {mode}: {WHY[mode]}
# Written by scripts/make_action_space_configs.py (see its docstring); trained by `tt-curves train`,
# 3 seeds on the PUMA, 1 on the planar arm, into models/action-spaces/{robot}_{mode}/seedS.
# Budget: {BUDGET_EPISODES} episodes of {EPISODE_S:g} s simulated time for every mode ({total} agent steps of
# {dt:g} s): the same simulated experience, the measure of what a robot would spend. {BUDGET_EPISODES} lets the 16
# per-step runs (4 modes x 3 PUMA seeds + 4 planar) finish in about 90 min on the 2-core machine, two at a
# time (7-13 min each, well under the 30-min limit). Held-out cost is logged every
# {EVAL_EVERY_EPISODES} episodes and before training (eval.at_start): a learning curve only, never a model choice.
# Why these settings: {"the observation of the per-step modes, one decision per episode" if episode else
    f"one agent step ({dt:g} s) and observation for all per-step modes so that only the action differs"};
# learning_rate {hp['learning_rate']:g} and log_std_init {hp['log_std_init']:g} were chosen by
# `tt-curves search` on 16 validation scenarios of the training distribution (results/action-spaces/search.md;
# the planar arm reuses the PUMA's choice); """ + (
        "gamma 0 (one decision per episode); " if episode else
        "gamma 0.98 (a ~1 s horizon: the time scale of the tracking errors); ") + """VecNormalize on
# observations and rewards. No reward_floor: an early end is charged the rest of the episode at the
# worst-case cost rate, and a floor on the training reward would make ending early cheap again.
"""
    return header + f"""name: {robot}_{mode}
env_id: {ROBOTS[robot]}
env_kwargs:
  controller: {controller}
  action_mode: {action_mode}
  episode_length: {EPISODE_S}
  agent_dt: {dt}
  randomize: true
algorithm: PPO
policy: MlpPolicy
hyperparameters: {ppo}
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: {hp['log_std_init']}
total_timesteps: {total}
n_envs: 2
vec_env: batched
seed: 0
normalize: {{norm_obs: true, norm_reward: true}}
eval: {{heldout: {robot}, eval_freq: {every}, at_start: true}}
checkpoint_freq: {every}
"""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--print-search", action="store_true", help="the tt-curves search command of each PUMA mode")
    args = p.parse_args()
    if args.print_search:
        for mode, grid in GRID.items():
            values = {key: ",".join(str(float(v)) for v in vs) for key, vs in grid.items()}
            print(f"tt-curves search --config configs/train/puma_{mode}.yaml --episodes {SEARCH_EPISODES} --grid "
                  f"hyperparameters.learning_rate={values['learning_rate']} "
                  f"policy_kwargs.log_std_init={values['log_std_init']}")
        return
    for robot in ROBOTS:
        for mode in MODES:
            path = ROOT / "configs" / "train" / f"{robot}_{mode}.yaml"
            path.write_text(config(robot, mode, CHOSEN[mode]))
            print(path.relative_to(ROOT))


if __name__ == "__main__":
    main()
