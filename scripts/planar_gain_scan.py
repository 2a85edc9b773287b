"""How much the planar HC/TT comparison depends on the (unpublished) planar gains.

Runs the stroke (cases 3/4) and the Table 3 sinusoid with the nominal gains and with neighbours, and
prints E_X, E_F and the smallest normal force after 1 s. Usage: python scripts/planar_gain_scan.py
"""

from __future__ import annotations

import numpy as np

from tt_envs.robots.planar.env import PlanarWallEnv


def run(controller: str, gains: dict, **kwargs) -> dict:
    env = PlanarWallEnv(controller=controller, gains=gains, **kwargs)
    env.reset(seed=0)
    while True:
        *_, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        if terminated or truncated:
            break
    m, log = env.episode_metrics(), env.episode_log()
    return {"E_X": m["position_sum"], "E_F": m["force_sum"], "min_Fn": log["normal_force"][log["t"] >= 1].min(),
            "diverged": info["diverged"]}


def main() -> None:
    hc_force = {"c1": 5.0, "c2": 20.0}  # the shared force loop: Kp c1 = 5, Ki c2 = 20
    variants = [("hybrid", {"kp": kp, "ki": ki, "kd": kd, "c1": hc_force["c1"] / kp, "c2": hc_force["c2"] / ki})
                for kp, ki, kd in ((200, 50, 20), (500, 100, 30), (1000, 200, 30))]
    variants += [("target_tracking", {**PlanarWallEnv.controllers["target_tracking"].nominal_gains, "c1": c1, "c2": c2})
                 for c1, c2 in ((2000, 10), (2000, 100), (5000, 150))]
    print("| controller | gains | stroke E_X | stroke E_F | stroke min F_n | sinusoid E_X | sinusoid E_F |")
    print("|---|---|---|---|---|---|---|")
    for controller, gains in variants:
        a = run(controller, gains, trajectory="constant_velocity", episode_length=12.0)
        b = run(controller, gains)
        nominal = " (nominal)" if gains == PlanarWallEnv.controllers[controller].nominal_gains else ""
        shown = ", ".join(f"{k}={v:g}" for k, v in gains.items())
        print(f"| {controller}{nominal} | {shown} | {a['E_X']:.4g} | {a['E_F']:.4g} | {a['min_Fn']:.2f} "
              f"| {b['E_X']:.4g} | {b['E_F']:.4g} |")


if __name__ == "__main__":
    main()
