"""The batched vector env's thread speed-up beside MuJoCo's own threaded ``mujoco.rollout`` on the same model.

    python scripts/bench_batched.py                  # batch of 8, 1 vs 2 threads, every env
    python scripts/bench_batched.py --envs TargetTrack-Planar-v0 --rounds 200 --out bench/batched.json

For each env: ``rollout`` steps 8 copies of the env's compiled model for the same number of physics
steps on the calling thread and on 2 pool threads (zero control: physics only); the vector env
(``tt_envs.vector.TargetTrackVectorEnv``, zero actions, its full ``step`` with info and autoreset) does
the same with ``num_threads`` 1 and 2. The figure of merit is the ratio of the two speed-ups
(ours / rollout's): 1.0 means our Python side and thread hand-off cost nothing that MuJoCo's C loop
does not also pay. Rounds alternate the four timings, so the machine's load moves them alike; the
median of the rounds is reported. Each timing is short (25 agent steps, 10-60 ms) and there are many
rounds: on a shared VM the speed of a core drifts by 30 % over seconds, and long timings in few rounds
let one drift land on one configuration. Run it on an otherwise idle machine: a speed-up needs free
cores.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
from mujoco import rollout

import tt_envs
from baselines.io import atomic_write_json
from tt_envs.vector import TargetTrackVectorEnv, max_threads

ENVS = tuple(tt_envs.ENV_IDS)


def measure(env_id: str, n_envs: int, agent_steps: int, rounds: int) -> dict[str, float]:
    """Seconds per physics step of each configuration, and the speed-ups."""
    probe = gym.make(env_id).unwrapped
    probe.reset(seed=0)
    model, fs = probe.model, int(probe.frame_skip)
    n_physics = agent_steps * fs
    datas = [mujoco.MjData(model) for _ in range(2)]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, probe.data, state, spec)
    initial = np.tile(state, (n_envs, 1))
    control = np.zeros((n_envs, n_physics, model.nu))
    # One thread: nthread=0 runs on the calling thread, as our 1-thread step does (nthread=1 would run on
    # a pool thread, which the scheduler may put on the other vCPU: on this project's VMs the two vCPUs'
    # speeds differ by up to 50 % for minutes, and the 1-thread timings then compared different cores).
    runners = {1: rollout.Rollout(nthread=0), 2: rollout.Rollout(nthread=2)}

    def mj_roll(threads: int) -> None:
        # rollout takes one MjData per thread (the calling thread's, for nthread=0).
        runners[threads].rollout([model] * n_envs, datas[:threads], initial, control, nstep=n_physics)

    name = tt_envs.registry.robot(env_id).name
    venvs = {th: TargetTrackVectorEnv(n_envs, robot=name, num_threads=th) for th in (1, 2)}
    zero = np.zeros((n_envs, *venvs[1].single_action_space.shape))
    for v in venvs.values():
        v.reset(seed=0)

    def ours(threads: int) -> None:
        v = venvs[threads]
        for _ in range(agent_steps):
            v.step(zero)  # autoreset: an ended env resets on its next step

    jobs = {"rollout_1": lambda: mj_roll(1), "rollout_2": lambda: mj_roll(2),
            "ours_1": lambda: ours(1), "ours_2": lambda: ours(2)}
    for fn in jobs.values():
        fn()  # warm-up: threads started, caches loaded
    samples: dict[str, list[float]] = {k: [] for k in jobs}
    for _ in range(rounds):
        for key, fn in jobs.items():
            t0 = time.perf_counter()
            fn()
            samples[key].append((time.perf_counter() - t0) / (n_physics * n_envs))
    for v in venvs.values():
        v.close()
    med = {k: statistics.median(v) for k, v in samples.items()}
    s_roll = med["rollout_1"] / med["rollout_2"]
    s_ours = med["ours_1"] / med["ours_2"]
    return {**{f"{k}_us_per_physics_step": 1e6 * v for k, v in med.items()},
            "rollout_speedup": s_roll, "ours_speedup": s_ours, "ratio": s_ours / s_roll,
            "ours_1_over_rollout_1": med["ours_1"] / med["rollout_1"]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", nargs="*", default=list(ENVS), help="env ids (default: all)")
    p.add_argument("--n-envs", type=int, default=8, help="batch size (default 8)")
    p.add_argument("--agent-steps", type=int, default=25, help="agent steps per timing (default 25)")
    p.add_argument("--rounds", type=int, default=60, help="alternating rounds; the median is reported (default 60)")
    p.add_argument("--out", type=Path, default=None, help="also write the figures to this JSON file")
    args = p.parse_args(argv)
    if max_threads() < 2:
        raise SystemExit("bench_batched: needs 2 threads (NUMBA_NUM_THREADS >= 2)")
    rows = {}
    print(f"{'env':26s} {'rollout x':>9s} {'ours x':>7s} {'ratio':>6s} {'ours_1/rollout_1':>17s}")
    for env_id in args.envs:
        r = rows[env_id] = measure(env_id, args.n_envs, args.agent_steps, args.rounds)
        print(f"{env_id:26s} {r['rollout_speedup']:9.2f} {r['ours_speedup']:7.2f} {r['ratio']:6.2f} "
              f"{r['ours_1_over_rollout_1']:17.2f}", flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(args.out, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
