"""``tt-bench``: how fast the inner loop runs, measured against raw MuJoCo in the same process.

    tt-bench                 # every registered env, full sizes -> bench/bench.json, bench.md, law_scaling.png
    tt-bench --quick         # small sizes (a smoke run, used by the tests)
    tt-bench --envs TargetTrack-Planar-v0

Per env, side by side in one run:

* ``raw``: a Python loop of ``mujoco.mj_step`` on the env's compiled model (what a Python user gets;
  ``raw_nstep`` is MuJoCo's own C loop, for context);
* ``inner``: our loop (controller + penalty contact + ``mj_step1/2`` + log) per physics step, for HC and
  TT, measured through ``env.step`` with one long agent step so the agent-step overhead is amortised;
* ``env.step`` rate per action mode at the default agent step, and ``gym.make_vec(..., "async")`` with
  2 envs;
* each control law alone (``controller_cost``: its compiled kernel called from compiled code), and
  the laws on synthetic n-joint chains (n = 3 ... 30) with O(n^2) and O(n^3) guides: the paper's
  computational claim.

The headline figures are ratios (ours / raw): machines here are noisy, absolute numbers are context.
Timings are the best of several repeats.
"""

from __future__ import annotations

import argparse
import io
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from tqdm import tqdm

import tt_envs
from baselines.io import atomic_write_bytes, atomic_write_json, atomic_write_text
from tt_envs.control.laws import HybridControl, TargetTrackingSerial
from tt_envs.envs.base import ACTION_MODES

CONTROLLERS = ("hybrid", "target_tracking")


def best_time(fn: Callable[[], Any], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_raw(env_id: str, n_steps: int, repeats: int) -> dict[str, float]:
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    m = env.model
    d = mujoco.MjData(m)
    d.qpos[:] = env.data.qpos

    def loop() -> None:
        for _ in range(n_steps):
            mujoco.mj_step(m, d)

    def nstep() -> None:
        mujoco.mj_step(m, d, n_steps)

    out = {"raw_us": best_time(loop, repeats) / n_steps * 1e6,
           "raw_nstep_us": best_time(nstep, repeats) / n_steps * 1e6}
    env.close()
    return out


def bench_inner(env_id: str, controller: str, n_steps: int, repeats: int) -> float:
    """Microseconds per physics step of the full inner loop, through env.step with one long agent step."""
    dt = gym.make(env_id).unwrapped.dt_physics
    span = n_steps * dt
    env = gym.make(env_id, controller=controller, agent_dt=span, episode_length=span * (repeats + 1)).unwrapped
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    env.step(zero)  # warm caches and lazy imports
    best = best_time(lambda: env.step(zero), repeats)
    env.close()
    return best / n_steps * 1e6


def bench_env_step(env_id: str, controller: str, n_agent_steps: int, repeats: int, **kwargs: Any) -> float:
    env = gym.make(env_id, controller=controller, **kwargs)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)

    def run() -> None:
        for _ in range(n_agent_steps):
            *_, terminated, truncated, _ = env.step(zero)
            if terminated or truncated:
                env.reset(seed=0)

    rate = n_agent_steps / best_time(run, repeats)
    env.close()
    return rate


def bench_async(env_id: str, n_agent_steps: int) -> float:
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="async")
    try:
        envs.reset(seed=0)
        zero = np.zeros(envs.action_space.shape)
        envs.step(zero)
        t0 = time.perf_counter()
        for _ in range(n_agent_steps):
            envs.step(zero)  # autoreset handles episode ends
        return 2 * n_agent_steps / (time.perf_counter() - t0)
    finally:
        envs.close()


def bench_law_scaling(sizes: list[int], calls: int, repeats: int) -> dict[str, list[float]]:
    """Microseconds per call of HC and TT on random well-conditioned n x n chains, two ways: the
    compiled kernel called from compiled code (``_Law.kernel_seconds``: the arithmetic alone) and the
    law object called from Python (``law(...)``: what a Python controller pays, call overhead included)."""
    rng = np.random.default_rng(0)
    names = ("hybrid", "target_tracking", "hybrid_python_call", "target_tracking_python_call")
    out: dict[str, list[float]] = {"n": [float(n) for n in sizes], **{k: [] for k in names}}
    gains = {"kp": 1.0, "ki": 1.0, "kd": 1.0, "c1": 1.0, "c2": 1.0}
    for n in sizes:
        J = rng.normal(size=(n, n)) + n * np.eye(n)
        delta = np.ones(n)
        delta[0] = 0.0  # one force direction, as in the paper's tasks
        X_e, V_e, F_e, F_d, g = rng.normal(size=(5, n))
        laws = (("hybrid", HybridControl(delta, gains)), ("target_tracking", TargetTrackingSerial(delta, gains)))
        for name, law in laws:
            out[name].append(1e6 * law.kernel_seconds(J, X_e, V_e, F_e, F_d, g, 1e-3, n_calls=calls, repeats=repeats))

            def call(law=law, args=(J, X_e, V_e, F_e, F_d, g, 1e-3)) -> None:
                for _ in range(calls):
                    law(*args)

            out[f"{name}_python_call"].append(1e6 * best_time(call, repeats) / calls)
    return out


def plot_scaling(path: Path, scaling: dict[str, list[float]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = np.array(scaling["n"])
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for name, style in (("hybrid", "o-"), ("target_tracking", "s-")):
        ax.loglog(n, scaling[name], style, label=f"{name}, compiled kernel")
        ax.loglog(n, scaling[f"{name}_python_call"], style[0] + ":", alpha=0.6, label=f"{name}, called from Python")
    ref = scaling["hybrid"][-1]
    ax.loglog(n, ref * (n / n[-1]) ** 2, "k--", lw=0.8, label="O(n^2) guide")
    ax.loglog(n, ref * (n / n[-1]) ** 3, "k-.", lw=0.8, label="O(n^3) guide")
    ax.set_xlabel("joints n")
    ax.set_ylabel("µs per control step")
    ax.set_title("Control-law cost per step on synthetic n-joint chains")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def markdown(results: dict[str, Any]) -> str:
    lines = ["# tt-bench", "", f"mode: {'quick' if results['quick'] else 'full'}; best of "
             f"{results['repeats']} repeats. Ratio = raw mj_step time / our inner-loop time per physics step "
             "(1.0 would be as fast as bare MuJoCo).", "",
             "| env | raw mj_step (µs) | raw nstep (µs) | inner HC (µs) | inner TT (µs) | ratio HC | ratio TT "
             "| env.step/s HC | env.step/s TT | async x2 steps/s | law HC (µs) | law TT (µs) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for env_id, r in results["envs"].items():
        lines.append(
            f"| {env_id} | {r['raw_us']:.2f} | {r['raw_nstep_us']:.2f} | {r['inner_us']['hybrid']:.1f} "
            f"| {r['inner_us']['target_tracking']:.1f} | {r['ratio']['hybrid']:.3f} "
            f"| {r['ratio']['target_tracking']:.3f} "
            f"| {r['env_step_per_s']['hybrid']:.0f} | {r['env_step_per_s']['target_tracking']:.0f} "
            f"| {r['async_steps_per_s']:.0f} | {r['law_us'].get('hybrid', float('nan')):.1f} "
            f"| {r['law_us'].get('target_tracking', float('nan')):.1f} |")
    lines += ["", "env.step/s per action mode (TT, randomize=True, default agent_dt 20 ms):", "",
              "| env | " + " | ".join(ACTION_MODES) + " |", "|---" * (len(ACTION_MODES) + 1) + "|"]
    for env_id, r in results["envs"].items():
        lines.append(f"| {env_id} | " + " | ".join(f"{r['env_step_per_s_mode'][m]:.0f}" for m in ACTION_MODES) + " |")
    s = results["law_scaling"]
    lines += ["", "Laws on synthetic chains (µs per call; kernel = compiled code calling the compiled law, "
              "Python = the law object called from Python):", "",
              "| n | HC kernel | TT kernel | HC/TT kernel | HC Python | TT Python | HC/TT Python |",
              "|---|---|---|---|---|---|---|"]
    for i, n in enumerate(s["n"]):
        h, t = s["hybrid"][i], s["target_tracking"][i]
        hp, tp = s["hybrid_python_call"][i], s["target_tracking_python_call"][i]
        lines.append(f"| {int(n)} | {h:.2f} | {t:.2f} | {h / t:.2f} | {hp:.2f} | {tp:.2f} | {hp / tp:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="tt-bench", description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="small sizes: a smoke run")
    p.add_argument("--out", type=Path, default=Path("bench"), help="output folder (default: bench/)")
    p.add_argument("--envs", nargs="*", default=None, help=f"env ids (default: all of {list(tt_envs.ENV_IDS)})")
    p.add_argument("--no-async", action="store_true", help="skip the async vector-env measurement")
    args = p.parse_args(argv)
    env_ids = args.envs or list(tt_envs.ENV_IDS)
    bad = [e for e in env_ids if e not in tt_envs.ENV_IDS]
    if bad:
        print(f"tt-bench: unknown env id(s) {bad}; registered: {list(tt_envs.ENV_IDS)}", file=sys.stderr)
        return 2
    repeats = 2 if args.quick else 5
    n_phys = 300 if args.quick else 5000
    n_agent = 20 if args.quick else 250
    sizes = [3, 6, 12] if args.quick else [3, 4, 6, 8, 12, 16, 20, 24, 30]
    results: dict[str, Any] = {"quick": args.quick, "repeats": repeats, "envs": {},
                               "numpy": np.__version__, "mujoco": mujoco.__version__}
    for env_id in tqdm(env_ids, desc="tt-bench", unit="env"):
        r: dict[str, Any] = bench_raw(env_id, n_phys, repeats)
        r["inner_us"] = {c: bench_inner(env_id, c, n_phys, repeats) for c in CONTROLLERS}
        r["ratio"] = {c: r["raw_us"] / r["inner_us"][c] for c in CONTROLLERS}
        r["env_step_per_s"] = {c: bench_env_step(env_id, c, n_agent, repeats) for c in CONTROLLERS}
        # TT with randomised scenarios (what training sees), per action mode.
        r["env_step_per_s_mode"] = {m: bench_env_step(env_id, "target_tracking", n_agent, repeats, action_mode=m,
                                                      randomize=True) for m in ACTION_MODES}
        r["async_steps_per_s"] = float("nan") if args.no_async else bench_async(env_id, n_agent)
        env = gym.make(env_id).unwrapped
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape))
        r["law_us"] = env.controller_cost(n_calls=200 if args.quick else 2000, repeats=repeats)
        env.close()
        results["envs"][env_id] = r
    results["law_scaling"] = bench_law_scaling(sizes, calls=100 if args.quick else 1000, repeats=repeats)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "bench.json", results)
    atomic_write_text(args.out / "bench.md", markdown(results))
    plot_scaling(args.out / "law_scaling.png", results["law_scaling"])
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
