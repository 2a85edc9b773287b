"""Write the action-space study's training configs, ``configs/train/ROBOT_MODE[_sac].yaml`` (issue: which
action space learns best; every action space learns, issue 31).

    python scripts/make_action_space_configs.py                 # the configs, from CHOSEN below
    python scripts/make_action_space_configs.py --print-search  # the tt-curves searches that chose them

Seven modes per robot (PUMA and planar arm), each with PPO (``ROBOT_MODE``) and SAC (``ROBOT_MODE_sac``),
all on today's stationary scenario family (``randomize: true``):

- ``torque``: the motor torques ``a * torque_scale`` plus the env's gravity compensation ``g(q)``
  (``torque_scale``: the nominal controller's torques, ``tt_envs.envs.scales``), no inner law;
- ``impedance`` / ``impedance_variable``: task-space impedance, target moves (and per-axis stiffness);
- ``residual_tt`` / ``residual_hc``: ``a * residual_scale`` on top of the paper's TT / HC law;
- ``gains_step``: the five TT gains ``K0 * 10**a`` every agent step;
- ``gains_episode``: the same gains, once per episode (``agent_dt`` = the episode).

One budget of simulated time per algorithm, ``BUDGET_EPISODES`` episodes of 15 s: PPO 1000, SAC 200
(a SAC step trains the networks too: about five times PPO's cost per simulated episode on these 2-core
machines, so 200 episodes take about as long as PPO's 1000). Every per-step mode uses the same agent
step (20 ms), observation, network and algorithm settings; only ``learning_rate`` and ``log_std_init``
differ, chosen by ``tt-curves search`` on validation scenarios of the training distribution (``CHOSEN``
holds what it picked; its table is ``results/action-spaces/search.md``). The held-out set is evaluated
only, as a learning curve.

Every config trains on the bounded reward (``reward_cap``, ``agents.envs.bounded_reward_wrapper``): a
step costs at most ``REWARD_CAP`` per simulated second, and an early end is charged that for every second
it cut off, so stopping stays dearer than finishing while one stop no longer outweighs a thousand
finished episodes in the reward statistics. The cap sits above the running cost of the modes' untrained
policies (gains and residual: under 1 per second; torque and impedance, which start without pressing
and without tracking: up to 25 per second).
"""

from __future__ import annotations

import argparse
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

ALGORITHMS = ("PPO", "SAC")
BUDGET_EPISODES = {"PPO": 1000, "SAC": 200}
EVAL_EVERY_EPISODES = {"PPO": 50, "SAC": 20}
EPISODE_S = 15.0
AGENT_DT = 0.02
ROBOTS = {"puma": "TargetTrack-PUMA-v0", "planar": "TargetTrack-Planar-v0"}
MODES = ("torque", "impedance", "impedance_variable", "residual_tt", "residual_hc", "gains_step", "gains_episode")
#: The bounded training reward's cap (cost per simulated second) of each mode.
REWARD_CAP = {"torque": 100.0, "impedance": 100.0, "impedance_variable": 100.0, "residual_tt": 10.0,
              "residual_hc": 10.0, "gains_step": 10.0, "gains_episode": 10.0}

#: Simulated episodes each search candidate trains for (SAC: a fifth of the budget, as PPO's 80 of 1000
#: would cost it 5 times as long).
SEARCH_EPISODES = {"PPO": 80, "SAC": 40}
#: The search grid (learning_rate x log_std_init) per algorithm and mode, every config searched again in
#: 0.5 (the bounded reward and the zero-action start change every one). log_std -1 is left out where
#: SB3's -2 is already the exploration the safety test holds; gains per episode, one decision per
#: episode, keeps it (0.3's search chose it).
GRID = {
    "PPO": {
        "torque": {"learning_rate": [3e-4, 1e-3], "log_std_init": [-3.0, -2.0]},
        "impedance": {"learning_rate": [3e-4, 1e-3], "log_std_init": [-3.0, -2.0]},
        "impedance_variable": {"learning_rate": [3e-4, 1e-3], "log_std_init": [-3.0, -2.0]},
        "residual_tt": {"learning_rate": [3e-4, 1e-3], "log_std_init": [-3.0, -2.0]},
        "residual_hc": {"learning_rate": [3e-4, 1e-3], "log_std_init": [-3.0, -2.0]},
        "gains_step": {"learning_rate": [3e-4, 1e-3], "log_std_init": [-3.0, -2.0]},
        "gains_episode": {"learning_rate": [3e-4, 1e-3], "log_std_init": [-2.0, -1.0]},
    },
    "SAC": {mode: {"learning_rate": [3e-4, 1e-3], "log_std_init": [-3.0, -2.0]} for mode in MODES},
}

#: What ``tt-curves search`` picked on the PUMA's validation scenarios (the planar arm reuses them).
#: Until a search has run for a config, its entry is the grid's default guess (marked in the header).
CHOSEN = {
    "PPO": {
        "torque": {"learning_rate": 3e-4, "log_std_init": -3.0},
        "impedance": {"learning_rate": 3e-4, "log_std_init": -3.0},
        "impedance_variable": {"learning_rate": 3e-4, "log_std_init": -3.0},
        "residual_tt": {"learning_rate": 1e-3, "log_std_init": -2.0},
        "residual_hc": {"learning_rate": 3e-4, "log_std_init": -3.0},
        "gains_step": {"learning_rate": 3e-4, "log_std_init": -2.0},
        "gains_episode": {"learning_rate": 1e-3, "log_std_init": -2.0},
    },
    "SAC": {
        "torque": {"learning_rate": 3e-4, "log_std_init": -3.0},
        "impedance": {"learning_rate": 3e-4, "log_std_init": -3.0},
        "impedance_variable": {"learning_rate": 1e-3, "log_std_init": -3.0},
        "residual_tt": {"learning_rate": 3e-4, "log_std_init": -3.0},
        "residual_hc": {"learning_rate": 3e-4, "log_std_init": -2.0},
        "gains_step": {"learning_rate": 1e-3, "log_std_init": -3.0},
        "gains_episode": {"learning_rate": 1e-3, "log_std_init": -2.0},
    },
}
#: The (algorithm, mode) pairs whose CHOSEN entry a search has confirmed (results/action-spaces/search.md).
SEARCHED = {(a, m) for a in ALGORITHMS for m in MODES}

WHY = {
    "torque": "the motor torques a * torque_scale (the nominal controller's torques beyond gravity) plus the "
              "env's gravity compensation g(q), no inner law: a = 0 holds the arm; the agent must learn to "
              "track and press from the reward alone.",
    "impedance": "task-space impedance: the action moves the tool's target pose; a spring-damper (OSC, "
                 "fixed stiffness) pulls the tool to it; a = 0 holds the start pose.",
    "impedance_variable": "task-space impedance with variable stiffness: target moves and a per-axis "
                          "stiffness kp * 10**a (robosuite's variable_kp); a = 0 holds the start pose.",
    "residual_tt": "a * residual_scale (0.1 x each motor's torque limit) on top of the paper's TT law; a = 0 is "
                   "the paper's TT.",
    "residual_hc": "a * residual_scale (0.1 x each motor's torque limit) on top of the paper's hybrid control "
                   "(HC); a = 0 is the paper's HC.",
    "gains_step": "the five TT gains K = K0 * 10**a (kp, ki, kd, c1, c2; K0 the paper's), set every agent step; "
                  "a = 0 is the paper's TT.",
    "gains_episode": "the five TT gains K = K0 * 10**a, set once per episode from the start observation "
                     "(a contextual bandit); a = 0 is the paper's TT.",
}
ACTION_MODE = {"torque": "torque", "impedance": "impedance", "impedance_variable": "impedance_variable",
               "residual_tt": "residual", "residual_hc": "residual", "gains_step": "gains", "gains_episode": "gains"}


def name(robot: str, mode: str, algorithm: str) -> str:
    return f"{robot}_{mode}" + ("" if algorithm == "PPO" else f"_{algorithm.lower()}")


def hyperparameters(algorithm: str, episode: bool, lr: float) -> str:
    if algorithm == "SAC":
        if episode:  # a contextual bandit: one transition per episode, every one trained on
            return (f"{{learning_rate: {lr:g}, buffer_size: 100000, batch_size: 64, tau: 0.02, gamma: 0.0, "
                    "train_freq: 1, gradient_steps: 1, learning_starts: 0, ent_coef: auto_0.1}")
        # 8 steps of each of the 2 envs per update, 8 gradient steps: one update per 2 transitions. The
        # entropy weight starts at 0.1, not SB3's 1: with normalised rewards 1 outweighs the critic at first
        # and pushes the std up, while the safe start's exp(-2) is already above the target entropy.
        return (f"{{learning_rate: {lr:g}, buffer_size: 200000, batch_size: 256, tau: 0.005, gamma: 0.98, "
                "train_freq: 8, gradient_steps: 8, learning_starts: 0, ent_coef: auto_0.1}")
    if episode:
        # 10 episodes per worker per update: 50 updates in the budget; gamma 0: one step per episode.
        return (f"{{learning_rate: {lr:g}, n_steps: 10, batch_size: 20, n_epochs: 10, gamma: 0.0, "
                "gae_lambda: 1.0, clip_range: 0.2, ent_coef: 0.0}")
    return (f"{{learning_rate: {lr:g}, n_steps: 512, batch_size: 256, n_epochs: 10, gamma: 0.98, "
            "gae_lambda: 0.95, clip_range: 0.2, ent_coef: 0.0}")


def config(robot: str, mode: str, algorithm: str, hp: dict[str, float]) -> str:
    episode = mode == "gains_episode"
    dt = EPISODE_S if episode else AGENT_DT
    steps_per_episode = round(EPISODE_S / dt)
    budget = BUDGET_EPISODES[algorithm]
    total = budget * steps_per_episode
    every = EVAL_EVERY_EPISODES[algorithm] * steps_per_episode
    controller = "hybrid" if mode == "residual_hc" else "target_tracking"
    searched = (algorithm, mode) in SEARCHED
    chosen = (f"learning_rate {hp['learning_rate']:g} and log_std_init {hp['log_std_init']:g} were chosen by\n"
              "# `tt-curves search` on 16 validation scenarios of the training distribution "
              "(results/action-spaces/search.md;\n# the planar arm reuses the PUMA's choice)" if searched else
              f"learning_rate {hp['learning_rate']:g} and log_std_init {hp['log_std_init']:g}: the grid's default "
              "guess,\n# not yet confirmed by `tt-curves search` (scripts/make_action_space_configs.py SEARCHED)")
    algo = ("PPO" if algorithm == "PPO" else
            "SAC with the agent library's safe start (agents/safe_start.py: the untrained policy acts near zero "
            "with std\n# exp(log_std_init), as PPO's does) and no uniform warm-up (learning_starts 0)")
    header = f"""# {robot}, action-space study, mode {mode}, {algorithm}: {WHY[mode]}
# Written by scripts/make_action_space_configs.py (see its docstring); trained by `tt-curves train`,
# 3 seeds on the PUMA, 1 on the planar arm, into models/action-spaces/{name(robot, mode, algorithm)}/seedS.
# Budget: {budget} episodes of {EPISODE_S:g} s simulated time ({total} agent steps of {dt:g} s), every mode
# alike for {algorithm}: the same simulated experience, the measure of what a robot would spend. Held-out
# cost is logged every {EVAL_EVERY_EPISODES[algorithm]} episodes and before training (eval.at_start): a
# learning curve only, never a model choice.
# Algorithm: {algo}.
# Why these settings: {"the observation of the per-step modes, one decision per episode" if episode else
    f"one agent step ({dt:g} s) and observation for all per-step modes so that only the action differs"};
# {chosen}; """ + (
        "gamma 0 (one decision per episode); " if episode else
        "gamma 0.98 (a ~1 s horizon: the time scale of the tracking errors); ") + f"""VecNormalize on
# observations and rewards; reward_cap {REWARD_CAP[mode]:g} (the bounded training reward: a step costs at most
# {REWARD_CAP[mode]:g} per simulated second, a stop that for every second it cut off; see the script).
"""
    return header + f"""name: {name(robot, mode, algorithm)}
env_id: {ROBOTS[robot]}
env_kwargs:
  controller: {controller}
  action_mode: {ACTION_MODE[mode]}
  episode_length: {EPISODE_S}
  agent_dt: {dt}
  randomize: true
algorithm: {algorithm}
policy: MlpPolicy
hyperparameters: {hyperparameters(algorithm, episode, hp["learning_rate"])}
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
reward_cap: {REWARD_CAP[mode]}
"""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--print-search", action="store_true", help="the tt-curves search command of each PUMA config")
    args = p.parse_args()
    if args.print_search:
        for algorithm, grids in GRID.items():
            for mode, grid in grids.items():
                values = {key: ",".join(str(float(v)) for v in vs) for key, vs in grid.items()}
                print(f"tt-curves search --config configs/train/{name('puma', mode, algorithm)}.yaml --episodes "
                      f"{SEARCH_EPISODES[algorithm]} --grid hyperparameters.learning_rate={values['learning_rate']} "
                      f"policy_kwargs.log_std_init={values['log_std_init']}")
        return
    for robot in ROBOTS:
        for algorithm in ALGORITHMS:
            for mode in MODES:
                path = ROOT / "configs" / "train" / f"{name(robot, mode, algorithm)}.yaml"
                path.write_text(config(robot, mode, algorithm, CHOSEN[algorithm][mode]))
                print(path.relative_to(ROOT))


if __name__ == "__main__":
    main()
