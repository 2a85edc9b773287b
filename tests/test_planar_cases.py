"""Acceptance of the paper's flat-wall cases 3 (HC) and 4 (TT), and of the Table 3 run."""

import numpy as np
import pytest

from baselines.runner import run_case
from baselines.suites import load_suite

SUITE = load_suite("planar")


@pytest.fixture(scope="module")
def results():
    cases = {c.case: c for c in SUITE.cases}
    return {name: run_case(SUITE, cases[name], time_laws=False) for name in ("3", "4", "table3-hc", "table3-tt")}


@pytest.mark.parametrize("name, rms_y", [("3", 0.025), ("4", 0.025), ("table3-hc", 1e-3), ("table3-tt", 1e-3)])
def test_flat_wall_holds_contact_and_force_and_tracks_y(results, name, rms_y):
    res = results[name]
    log, row = res.log, res.row
    t = log["t"]
    assert not row["diverged"]
    assert row["contact_held_after_1s"], f"contact lost after 1 s (min F_n {row['min_normal_force_after_1s']:.3f} N)"
    window = (t >= 2.0) & (t <= 12.0)
    mean_force = log["f"][window, 0].mean()
    assert abs(mean_force - 10.0) < 0.5, mean_force
    assert row["mean_force_2_12"] == pytest.approx(mean_force)
    e_y = log["x_des"][window, 1] - log["x"][window, 1]
    assert np.sqrt(np.mean(e_y**2)) < rms_y
    # x is the force direction: no position error is counted there.
    assert not log["X_e"][:, 0].any()


def test_target_tracking_tracks_the_table3_sinusoid_better_than_hybrid(results):
    # With our nominal gains the paper's ordering for position (Table 3: 58.22 HC vs 0.4402 TT) holds;
    # scripts/planar_gain_scan.py shows it flips for a stiffer HC (Kp = 1000), so this guards the defaults.
    assert results["table3-tt"].row["position_sum"] < results["table3-hc"].row["position_sum"]
