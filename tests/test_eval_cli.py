"""tt-eval end to end on a short run, and its input checking."""

import json
import math

import pytest

from baselines.evaluate import main
from baselines.io import atomic_write_json
from baselines.suites import SuiteError, load_suite


def test_eval_writes_json_markdown_and_plots(tmp_path, capsys):
    out = tmp_path / "planar"
    assert main(["--suite", "planar", "--cases", "3", "4", "1", "--episode-length", "0.5", "--out", str(out)]) == 0
    data = json.loads((out / "results.json").read_text())
    rows = {r["case"]: r for r in data["rows"]}
    assert set(rows) == {"3", "4", "1"}
    for r in rows.values():
        for key in ("suite", "case", "env_id", "controller", "force_sum", "position_sum", "force_integral",
                    "position_rms", "diverged", "paper"):
            assert key in r
        assert r["env_id"] == "TargetTrack-Planar-v0" and r["episode_length"] == pytest.approx(0.5)
    assert rows["3"]["paper"] == {"force_sum": 2409.0, "position_sum": 124.7}
    assert rows["1"]["force_sum"] == 0.0  # position control has no force direction
    ratio = data["ratios"][0]
    assert (ratio["hc"], ratio["tt"]) == ("3", "4")
    assert ratio["metrics"]["force_sum"]["paper"] == pytest.approx(2409 / 873.5)
    assert ratio["metrics"]["force_sum"]["ours"] == pytest.approx(rows["3"]["force_sum"] / rows["4"]["force_sum"])
    assert set(data["controller_cost_us"]) == {"hybrid", "target_tracking"}
    md = (out / "results.md").read_text()
    assert "| 3 | hybrid | reconstructed |" in md and "HC / TT ratios" in md and "Controller cost" in md
    for case in ("3", "4", "1"):
        assert (out / f"{case}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*.tmp"))
    assert "# Suite `planar`" in capsys.readouterr().out


def test_unknown_suite_or_case_exits_2_with_message(tmp_path, capsys):
    assert main(["--suite", "nope", "--out", str(tmp_path)]) == 2
    assert "no suite 'nope'" in capsys.readouterr().err
    assert main(["--suite", "planar", "--cases", "99", "--out", str(tmp_path)]) == 2
    assert "unknown case(s) ['99']" in capsys.readouterr().err


@pytest.mark.parametrize("text, match", [
    ("env_id: X\ncases: [{case: a, source: paper}]\n", "missing required key 'controller'"),
    ("env_id: X\ncases: [{case: a, source: guess, controller: hybrid}]\n", "source='guess'"),
    ("env_id: X\ncases: [{case: a, source: paper, controller: hybrid, colour: red}]\n", "unknown key"),
    ("env_id: X\ncases: []\n", "non-empty list"),
    ("env_id: X\ncases: [{case: a, source: paper, controller: hybrid}]\npairs: [[a, b]]\n", "pair"),
    ("env_id: [unclosed\n", "not valid YAML"),
])
def test_malformed_suite_files_name_the_problem(tmp_path, text, match):
    (tmp_path / "bad.yaml").write_text(text)
    with pytest.raises(SuiteError, match=match):
        load_suite("bad", tmp_path)


def test_every_planar_case_is_marked_with_its_source():
    suite = load_suite("planar")
    assert len(suite.cases) == 16
    sources = {c.case: c.source for c in suite.cases}
    assert sources["table3-hc"] == "paper" and sources["7"] == "defined" and sources["3"] == "reconstructed"
    assert all(c.paper for c in suite.cases)


def test_atomic_write_keeps_the_old_file_when_serialising_fails(tmp_path):
    path = tmp_path / "r.json"
    atomic_write_json(path, {"a": 1})
    with pytest.raises(TypeError):
        atomic_write_json(path, {"a": object()})
    assert json.loads(path.read_text()) == {"a": 1}
    atomic_write_json(path, {"b": math.inf})
    assert not list(tmp_path.glob(".*.tmp"))
