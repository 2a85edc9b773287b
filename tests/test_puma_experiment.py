"""The paper's PUMA experiment (Table 5, Figs. 6-7): `tt-eval --suite puma`, full 15 s, both controllers."""

import json

import numpy as np
import pytest

from baselines.evaluate import main
from baselines.suites import load_suite


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory):
    out = tmp_path_factory.mktemp("puma_eval")
    assert main(["--suite", "puma", "--out", str(out)]) == 0
    data = json.loads((out / "results.json").read_text())
    return out, data, {r["case"]: r for r in data["rows"]}


def test_suite_is_table5_with_the_paper_numbers():
    suite = load_suite("puma")
    assert suite.env_id == "TargetTrack-PUMA-v0" and suite.pairs == (("hc", "tt"),)
    cases = {c.case: c for c in suite.cases}
    assert cases["hc"].controller == "hybrid" and cases["tt"].controller == "target_tracking"
    assert cases["hc"].paper == {"position_sum_z": 8.4, "force_sum_x": 2.4e3}
    assert cases["tt"].paper == {"position_sum_z": 1.6e-4, "force_sum_x": 7.2e2}
    assert all(c.source == "paper" for c in suite.cases)


@pytest.mark.parametrize("case", ["hc", "tt"])
def test_both_controllers_run_15_s_and_hold_10_n_of_contact_after_1_s(evaluation, case):
    _, _, rows = evaluation
    r = rows[case]
    assert not r["diverged"] and r["episode_length"] == pytest.approx(15.0)
    assert r["contact_held_after_1s"] and r["min_normal_force_after_1s"] > 9.5
    assert abs(r["mean_force_2_12"] - 10.0) < 0.05
    for key in ("position_sum_z", "force_sum_x"):
        assert np.isfinite(r[key]) and r[key] > 0


def test_report_puts_table5_beside_ours_with_ratios_cost_and_figures(evaluation):
    out, data, rows = evaluation
    md = (out / "results.md").read_text()
    assert "position_sum_z paper" in md and "force_sum_x paper" in md and "HC / TT ratios" in md
    assert "| hc | hybrid | paper |" in md and "| tt | target_tracking | paper |" in md
    assert "## Controller cost" in md
    assert set(data["controller_cost_us"]) == {"hybrid", "target_tracking"}
    for case in ("hc", "tt"):
        assert (out / f"{case}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ratio = data["ratios"][0]["metrics"]
    assert ratio["force_sum_x"]["paper"] == pytest.approx(2.4e3 / 7.2e2)
    # Regression guards on what we measure (see the README's PUMA note for why they differ from Table 5):
    # force: TT has the smaller error, as in the paper (TT's Kd dF_e/dt damps the contact; HC has no rate term).
    assert ratio["force_sum_x"]["agrees"] is True
    # position: with the paper's gains HC's joint PID (6e3 N m/rad, ~6e4 N/m at the tool) tracks z far
    # better than TT's 2e3 N/m virtual spring on a ~31 kg task mass (zeta ~ 0.02), unlike Table 5.
    assert rows["hc"]["position_sum_z"] < rows["tt"]["position_sum_z"]
    assert rows["hc"]["position_rms"] < 1e-4 and rows["tt"]["position_rms"] < 2e-3
