"""tt-headroom identify (studies/headroom/identify.py, issue 22 part 1): one committed planar cell copied into a
temporary map and identified with tiny budgets, then what must hold: the new key beside untouched old ones, replicas
that really differ in noise seed and bias and never use a held-out seed, held-out scores equal to an independent
re-run, resuming, the report from the JSON alone (byte-equal on re-run) and the checks at the door."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import tt_envs  # noqa: F401
from studies.headroom import cells, cli, episodes, identify

ROOT = Path(__file__).resolve().parents[1]
CELL = ROOT / "results" / "headroom" / "cells" / "planar-stationary.json"
N, K, M, TRIALS = 2, 2, 2, 4
TINY = ["--robots", "planar", "--families", "stationary", "--ident-first", str(N), "--replicas", str(K),
        "--oracle-trials", str(TRIALS), "--context-scenarios", str(M), "--context-trials", str(TRIALS), "--quiet"]


def _bare_cell() -> dict:
    """The committed cell as ``tt-headroom run`` wrote it: without the identification stage's key."""
    doc = json.loads(CELL.read_text())
    doc.pop("identification", None)
    return doc


@pytest.fixture(scope="module")
def original() -> dict:
    # Cut to one oracle row with a 4-trial old oracle, so that scenario 1's old oracle is computed here
    # (the recompute path) while scenario 0's is read from the cell.
    doc = _bare_cell()
    doc["scenarios"] = doc["scenarios"][:1]
    doc["first"] = 1
    doc["settings"]["oracle_trials"] = TRIALS
    return doc


@pytest.fixture(scope="module")
def out(tmp_path_factory, original) -> Path:
    d = tmp_path_factory.mktemp("ident")
    (d / "cells").mkdir()
    (d / "cells" / CELL.name).write_text(json.dumps(original))
    assert cli.main(["identify", *TINY, "--out", str(d)]) == 0
    return d


@pytest.fixture(scope="module")
def doc(out) -> dict:
    return json.loads((out / "cells" / CELL.name).read_text())


def _no_simulation(monkeypatch):
    def boom(*_a, **_k):
        raise AssertionError("simulated an episode")

    monkeypatch.setattr(episodes, "run_task", boom)
    monkeypatch.setattr(identify, "identify_cell", boom)


def _heldout_cost(doc: dict, x: list[float], i: int) -> float:
    """The episode re-run from scratch: a fresh env with the held-out keywords, reset as tt-eval does."""
    cell = cells.make_cells([doc["robot"]], [doc["family"]])[0]
    d = doc["identification"]
    env = gym.make(cell.env_id, **cells.eval_kwargs(cell, identify.cell_settings(doc), d["law"], d["gain_decades"]))
    try:
        action = np.clip(np.asarray(x) / d["gain_decades"], -1.0, 1.0)
        env.reset(seed=doc["settings"]["eval_seed"] + i, options=cell.heldout.options(i))
        while True:
            _, _, term, trunc, info = env.step(action)
            if term or trunc:
                return float(info["episode_metrics"]["cost"])
    finally:
        env.close()


def test_structure_and_old_keys_untouched(doc, original):
    assert {k: v for k, v in doc.items() if k != "identification"} == original
    d = doc["identification"]
    assert (d["n_oracle"], d["replicas"], d["law"]) == (N, K, original["best_constant_law"])
    rows = d["scenarios"]
    assert [r["index"] for r in rows] == list(range(N))
    heldout = original["laws"][d["law"]]["heldout_costs"]
    for r in rows:
        assert r["best_constant"] == heldout[r["index"]]
        assert len(r["replica_seeds"]) == len(r["replica_biases"]) == K
        assert r["curve"]["episodes"][-1] == TRIALS * K
        # The warm start is the best constant and is one of the trials: the search never loses to it.
        assert r["replica_objective"] <= r["replica_objective_best_constant"]
    assert [r["oracle_constant_source"] for r in rows] == ["cell", "identify"]
    assert rows[0]["oracle_constant"] == original["scenarios"][0]["oracle_constant"]
    means = {k: float(np.mean([r[k] for r in rows])) for k in ("best_constant", "identifiable_oracle",
                                                                "oracle_constant", "task_context")}
    for k, v in means.items():
        assert d[k] == v
    bc, io = means["best_constant"], means["identifiable_oracle"]
    assert d["identifiable_headroom"] == (bc - io) / bc
    assert d["best_constant_all"] == original["laws"][d["law"]]["heldout_mean"]
    tc = d["task_context_map"]
    assert len(tc["training"]) == M and len(tc["heldout_costs"]) == original["n_heldout"] == 20
    assert d["task_context_all"] == float(np.mean(tc["heldout_costs"]))
    assert d["episodes"] == N * TRIALS * K + N + TRIALS + M * TRIALS * K + 20  # one old oracle recomputed


def test_replicas_differ_and_avoid_heldout_seeds(doc):
    cell = cells.make_cells(["planar"], ["stationary"])[0]
    settings = identify.cell_settings(doc)
    d = doc["identification"]
    lo, hi = d["bias_range"]
    assert lo < 0 < hi
    seeds = [s for r in d["scenarios"] for s in r["replica_seeds"]] + \
            [s for t in d["task_context_map"]["training"] for s in t["replica_seeds"]]
    assert len(set(seeds)) == len(seeds) == (N + M) * K
    forbidden = (cell.forbidden_seeds(settings.eval_seed) | set(cells.training_seeds(cell, settings))
                 | set(cells.validation_seeds(cell, settings)) | set(d["settings"]["context_seeds"]))
    assert set(range(settings.eval_seed, settings.eval_seed + 20)) <= forbidden  # the held-out episodes' seeds
    assert not set(seeds) & forbidden
    for r in d["scenarios"]:
        b = r["replica_biases"]
        assert len(set(b)) == K and all(lo <= v <= hi for v in b) and r["heldout_bias"] not in b
        assert b == [identify.replica_bias(s, lo, hi) for s in r["replica_seeds"]]
    # The context scenarios are training draws (the cell's training stream), never held-out ones.
    assert d["settings"]["context_seeds"][:settings.per_trial] == cells.training_seeds(cell, settings)[:M]


def test_replica_objective_is_the_replicas_mean(doc):
    """The recorded replica objective of the tuned vector re-run: each replica the scenario pinned with its
    re-drawn bias, reset with its own seed."""
    cell = cells.make_cells(["planar"], ["stationary"])[0]
    d = doc["identification"]
    r = d["scenarios"][0]
    key = episodes.kwargs_json(cells.eval_kwargs(cell, identify.cell_settings(doc), d["law"], d["gain_decades"]))
    lo, hi = d["bias_range"]
    costs = [episodes.run_task(episodes.EpisodeTask(cell.env_id, key, "constant", tuple(r["identifiable_oracle_log10"]),
                                                    s, sc)).cost
             for s, sc in identify.replicas_of(cell.heldout.scenarios[0], r["replica_seeds"], lo, hi)]
    assert len(set(costs)) == K  # different noise and bias: different episodes
    assert float(np.mean(costs)) == r["replica_objective"]


def test_heldout_scores_equal_an_independent_rerun(doc):
    d = doc["identification"]
    for r in d["scenarios"]:
        assert _heldout_cost(doc, r["identifiable_oracle_log10"], r["index"]) == r["identifiable_oracle"]
    tc = d["task_context_map"]
    assert _heldout_cost(doc, tc["heldout_log10"][1], 1) == tc["heldout_costs"][1] == d["scenarios"][1]["task_context"]


def test_context_map_fits_and_clips():
    feats = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]
    model = identify.fit_context(feats, [[0.0], [1.0], [2.0]], ridge=0.0)
    sc = {"desired_force": 10 ** 1.5, "trajectory_amplitude": 1.0, "trajectory_period": 1.0}
    assert identify.predict_context(model, sc, 2.0) == pytest.approx([1.5])
    assert identify.predict_context(model, {**sc, "desired_force": 1e9}, 3.0) == [2.0]  # to the tuned gains' range
    assert identify.predict_context(model, {**sc, "desired_force": 1e9}, 1.0) == [1.0]  # and to the box


def test_resume_skips_and_report_is_reproducible(out, monkeypatch, tmp_path):
    before = (out / "cells" / CELL.name).read_bytes()
    _no_simulation(monkeypatch)
    assert cli.main(["identify", *TINY, "--out", str(out)]) == 0
    assert (out / "cells" / CELL.name).read_bytes() == before
    rep = tmp_path / "identification"
    assert cli.main(["identify-report", "--cells", str(out), "--out", str(rep)]) == 0
    first = {p.name: p.read_bytes() for p in rep.iterdir()}
    assert set(first) == {"summary.json", "identification.md"}
    assert cli.main(["identify-report", "--cells", str(out), "--out", str(rep)]) == 0
    assert {p.name: p.read_bytes() for p in rep.iterdir()} == first
    rows = json.loads(first["summary.json"])
    d = json.loads(before)["identification"]
    assert len(rows) == 1
    for k in identify.SUMMARY_FIELDS:
        assert k in rows[0]
    assert rows[0]["identifiable_headroom"] == d["identifiable_headroom"] and rows[0]["n_oracle"] == N
    assert rows[0]["oracle_constant_recomputed"] == [1]


def test_report_without_identified_cells_writes_nothing(tmp_path, monkeypatch, capsys):
    _no_simulation(monkeypatch)
    (tmp_path / "cells").mkdir()
    (tmp_path / "cells" / CELL.name).write_text(json.dumps(_bare_cell()))
    assert cli.main(["identify-report", "--cells", str(tmp_path), "--out", str(tmp_path / "r")]) == 0
    assert not (tmp_path / "r").exists() and "no cell" in capsys.readouterr().err
    assert cli.main(["identify-report", "--cells", str(tmp_path / "none"), "--out", str(tmp_path / "r")]) == 2
    assert "no cell files" in capsys.readouterr().err


@pytest.mark.parametrize(("extra", "message"), [
    (["--ident-first", "0"], "--ident-first=0 must be an integer >= 1"),
    (["--replicas", "0"], "--replicas=0 must be an integer >= 1"),
    (["--oracle-trials", "0"], "--oracle-trials=0 must be an integer >= 1"),
    (["--context-scenarios", "0"], "--context-scenarios=0 must be an integer >= 1"),
    (["--ident-first", "21"], "--ident-first=21 must be <= 20"),
    (["--context-ridge", "-1"], "--context-ridge=-1.0 must be a finite number >= 0"),
    (["--robots", "scara"], "--robots: robot='scara' is not allowed"),
    (["--families", "wobble"], "--families: family='wobble' is not allowed"),
    (["--families", "force_steps"], "no cell planar-force_steps"),
])
def test_bad_input_refused_at_the_door(tmp_path, monkeypatch, capsys, extra, message):
    _no_simulation(monkeypatch)
    (tmp_path / "cells").mkdir()
    (tmp_path / "cells" / CELL.name).write_text(json.dumps(_bare_cell()))
    base = ["identify", "--robots", "planar", "--families", "stationary", "--quiet", "--out", str(tmp_path)]
    assert cli.main([*base, *extra]) == 2
    assert message in capsys.readouterr().err
    assert "identification" not in json.loads((tmp_path / "cells" / CELL.name).read_text())
