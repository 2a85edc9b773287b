"""tt-eval --suite stewart end to end on a short run: Table 8 beside ours, plots, controller cost."""

import json

import pytest

from baselines.evaluate import main
from baselines.suites import load_suite

TABLE8 = {
    "hc": {"position_sum_x": 5.0984, "position_sum_y": 0.0, "force_sum_z": 2.3428,
           "position_sum_rx": 0.0, "position_sum_ry": 0.0012, "position_sum_rz": 0.0},
    "tt": {"position_sum_x": 44.6526, "position_sum_y": 0.0, "force_sum_z": 174.4670,
           "position_sum_rx": 0.0, "position_sum_ry": 11.0496, "position_sum_rz": 0.0},
}


def test_suite_file_carries_table_8_per_axis():
    suite = load_suite("stewart")
    cases = {c.case: c for c in suite.cases}
    assert suite.env_id == "TargetTrack-Stewart-v0" and ("hc", "tt") in suite.pairs
    assert cases["hc"].controller == "hybrid" and cases["tt"].controller == "target_tracking"
    assert cases["hc"].source == cases["tt"].source == "paper"
    for name, paper in TABLE8.items():
        assert cases[name].paper == paper
        assert cases[f"{name}-sim"].paper == paper and cases[f"{name}-sim"].kwargs["pose_source"] == "simulator"


def test_eval_writes_json_markdown_plots_and_controller_cost(tmp_path):
    out = tmp_path / "stewart"
    assert main(["--suite", "stewart", "--cases", "hc", "tt", "--episode-length", "0.3", "--out", str(out)]) == 0
    data = json.loads((out / "results.json").read_text())
    rows = {r["case"]: r for r in data["rows"]}
    assert set(rows) == {"hc", "tt"}
    for name, r in rows.items():
        assert r["paper"] == TABLE8[name] and not r["diverged"]
        for key in TABLE8[name]:
            assert key in r
        assert r["fk_residual_max"] <= 1e-12 and r["episode_length"] == pytest.approx(0.3)
    ratio = data["ratios"][0]
    assert (ratio["hc"], ratio["tt"]) == ("hc", "tt")
    assert ratio["metrics"]["force_sum_z"]["paper"] == pytest.approx(2.3428 / 174.4670)
    cost = data["controller_cost_us"]
    assert set(cost) == {"target_tracking", "hybrid", "target_tracking+fk", "hybrid+fk"}
    assert all(v > 0 for v in cost.values())
    md = (out / "results.md").read_text()
    assert "| hc | hybrid | paper |" in md and "Controller cost" in md and "HC / TT ratios" in md
    for case in ("hc", "tt"):
        assert (out / f"{case}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
