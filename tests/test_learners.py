"""tt-headroom learn (studies/headroom/learners.py, issue 22 part 2): the gain maps against independent
computation, the lookup's model choice on synthetic labels, the bootstrap's exact cases, and one tiny run of
both learners on a copy of the committed planar cell: held-out costs equal to an independent re-run that
holds the best constant for T_id and then the recorded switch, no held-out seed in any training choice,
episode counts as the formulas say, resuming without simulation and the report's learner rows."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import tt_envs  # noqa: F401
from studies.headroom import cells, cli, learners
from studies.headroom.identify import cell_settings

ROOT = Path(__file__).resolve().parents[1]
CELL = ROOT / "results" / "headroom" / "cells" / "planar-stationary.json"
M, TRIALS, POOL, BATCH, GENS = 3, 2, 3, 2, 1
TINY = ["--robots", "planar", "--families", "stationary", "--min-headroom", "-1", "--seeds", "0",
        "--label-scenarios", str(M), "--label-replicas", "1", "--label-trials", str(TRIALS), "--pool", str(POOL),
        "--batch", str(BATCH), "--generations", str(GENS), "--quiet"]


# ------------------------------------------------------------------ pure parts
def test_gain_maps_equal_independent_computation():
    rng = np.random.default_rng(0)
    mean, std = rng.normal(size=4), rng.uniform(0.5, 2, size=4)
    phi = rng.normal(size=4)
    z = (phi - mean) / std
    b, w = rng.normal(size=3), rng.normal(size=(3, 4))
    lo, hi = (-0.5,) * 3, (0.5,) * 3
    lin = learners.GainMap("linear", tuple(b), lo, hi, tuple(mean), tuple(std), w=tuple(w.ravel()))
    assert np.array_equal(lin(phi), np.clip(b + w @ z, -0.5, 0.5))
    tz, ty = rng.normal(size=(6, 4)), rng.normal(size=(6, 3)) * 0.1
    knn = learners.GainMap("knn", (0.0,) * 3, (-9,) * 3, (9,) * 3, tuple(mean), tuple(std),
                           train_z=tuple(tz.ravel()), train_y=tuple(ty.ravel()), k=2)
    near = sorted(range(6), key=lambda i: float(np.sum((tz[i] - z) ** 2)))[:2]
    assert np.allclose(knn(phi), ty[near].mean(axis=0))
    # A feature beyond the training range is clipped to it before the map: no extrapolation.
    zlo, zhi = (-1.0,) * 4, (1.0,) * 4
    clipped = learners.GainMap("linear", tuple(b), (-9,) * 3, (9,) * 3, tuple(mean), tuple(std), w=tuple(w.ravel()),
                               zlo=zlo, zhi=zhi)
    far = mean + 50 * std
    assert np.allclose(clipped(far), b + w @ np.ones(4))
    fixed = learners.GainMap("fixed", (0.1, 0.9, -0.9), lo, hi)
    assert fixed(phi).tolist() == [0.1, 0.5, -0.5]


def test_lookup_chooses_the_model_the_labels_support():
    rng = np.random.default_rng(1)
    phis = rng.normal(size=(120, 3))
    step = np.where(phis[:, :1] > 0, 0.8, -0.8) * np.ones((1, 2))  # a step in feature 0: neighbours, not a line
    g, info = learners.fit_lookup(phis, step, step.min(axis=0), step.max(axis=0))
    assert g.kind == "knn" and info["chosen"].startswith("knn")
    line = phis @ np.array([[0.3, -0.2], [0.0, 0.1], [0.0, 0.0]]) + 0.01 * rng.normal(size=(120, 2))
    g, info = learners.fit_lookup(phis, line, line.min(axis=0), line.max(axis=0))
    assert info["chosen"].startswith("ridge")
    noise = 0.1 * rng.normal(size=(120, 2))  # labels that features do not explain: the mean wins
    g, info = learners.fit_lookup(phis, noise, noise.min(axis=0), noise.max(axis=0))
    assert info["chosen"] == "mean" and np.allclose(g(phis[0]), noise.mean(axis=0))


def test_bootstrap_exact_cases():
    base = np.array([1.0, 2.0, 4.0])
    lo, hi = learners.bootstrap_rel_change(np.tile(0.9 * base, (3, 1)), base, n_boot=200)
    assert lo == pytest.approx(-0.1) and hi == pytest.approx(-0.1)
    lo, hi = learners.bootstrap_rel_change(np.vstack([0.8 * base, 1.2 * base]), base, n_boot=2000)
    assert lo < 0 < hi


# ------------------------------------------------------------------ one tiny run
@pytest.fixture(scope="module")
def run(tmp_path_factory) -> tuple[Path, Path, dict]:
    d = tmp_path_factory.mktemp("learn")
    (d / "cells").mkdir()
    (d / "cells" / CELL.name).write_text(CELL.read_text())
    out = d / "identification"
    assert cli.main(["learn", *TINY, "--cells", str(d), "--out", str(out)]) == 0
    return d, out, json.loads((out / "learners" / CELL.name).read_text())


def _switch_cost(doc: dict, rec: dict, x1: list[float], i: int) -> float:
    """Held-out episode ``i`` from scratch: best constant for T_id, then ``x1`` to the end."""
    cell = cells.make_cells([doc["robot"]], [doc["family"]])[0]
    law = doc["best_constant_law"]
    dec = doc["laws"][law]["gain_decades"]
    kw = cells.eval_kwargs(cell, cell_settings(doc), law, dec)
    kw["agent_dt"] = rec["t_id"]
    env = gym.make(cell.env_id, **kw)
    try:
        env.reset(seed=doc["settings"]["eval_seed"] + i, options=cell.heldout.options(i))
        a = np.clip(np.asarray(rec["best_constant_log10"]) / dec, -1, 1)
        while True:
            _, _, term, trunc, info = env.step(a)
            if term or trunc:
                return float(info["episode_metrics"]["cost"])
            a = np.clip(np.asarray(x1) / dec, -1, 1)
    finally:
        env.close()


def test_heldout_costs_equal_an_independent_rerun(run):
    _, _, rec = run
    doc = json.loads(CELL.read_text())
    for name in ("sysid", "contextual"):
        r = rec["learners"][name]["0"]
        for i in (0, 7):
            assert r["heldout_costs"][i] == pytest.approx(_switch_cost(doc, rec, r["heldout_x1"][i], i), rel=1e-12)
    # Held with the best constant all along, the switch env reproduces the cell's own held-out scores (those
    # that finish: an early end is caught at the end of its agent step, which differs between the two).
    x0 = rec["best_constant_log10"]
    law = doc["laws"][doc["best_constant_law"]]
    assert _switch_cost(doc, rec, x0, 3) == pytest.approx(law["heldout_costs"][3], rel=1e-12)
    own = rec["best_constant_switch_env"]
    for mine, theirs, early in zip(own["heldout_costs"], law["heldout_costs"], own["heldout_ended_early"],
                                   strict=True):
        if not early:
            assert mine == pytest.approx(theirs, rel=1e-12)


def test_no_heldout_seed_and_budgets_counted(run):
    _, _, rec = run
    doc = json.loads(CELL.read_text())
    cell = cells.make_cells(["planar"], ["stationary"])[0]
    bad = cell.forbidden_seeds(doc["settings"]["eval_seed"])
    s = rec["learners"]["sysid"]["0"]
    c = rec["learners"]["contextual"]["0"]
    assert not (set(s["training_seeds"]) | set(c["pool_seeds"])) & bad
    assert not set(s["training_seeds"]) & set(c["pool_seeds"])
    assert s["episodes"] == M + M * 1 * TRIALS and len(s["labels"]) == M
    assert len(c["history"]) == GENS and c["history"][-1]["episodes"] == c["episodes"]
    assert (c["episodes"] - POOL) % BATCH == 0 and c["episodes"] > POOL
    for name, bm in rec["budget_matched"].items():
        assert bm["episodes"] <= rec["learners"][name]["0"]["episodes"]
        assert len(bm["heldout_costs"]) == 20


def test_resume_and_report(run, monkeypatch):
    d, out, rec = run
    before = (out / "learners" / CELL.name).read_bytes()

    def boom(*_a, **_k):
        raise AssertionError("simulated")

    monkeypatch.setattr(learners, "run_switch", boom)
    monkeypatch.setattr(learners, "search_constant", boom)
    assert cli.main(["learn", *TINY, "--cells", str(d), "--out", str(out)]) == 0
    assert (out / "learners" / CELL.name).read_bytes() == before
    assert cli.main(["identify-report", "--cells", str(d), "--out", str(out)]) == 0
    first = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert set(first) == {"summary.json", "identification.md", "gains.png"}
    assert cli.main(["identify-report", "--cells", str(d), "--out", str(out)]) == 0
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == first
    row = json.loads(first["summary.json"])[0]
    e = row["learners"]["sysid"]
    assert {"seeds", "mean", "rel_change_ci95", "episodes"} <= set(e)
    n = row["n_oracle"]
    assert e["mean"] == pytest.approx(np.mean(rec["learners"]["sysid"]["0"]["heldout_costs"][:n]))
    assert e["rel_change_ci95"][0] <= e["rel_change"] <= e["rel_change_ci95"][1] + 1e-12
    assert row["budget_matched_constant"] is not None
    assert "Learners that identify" in first["identification.md"].decode()


@pytest.mark.parametrize(("extra", "message"), [
    (["--label-scenarios", "1"], "--label-scenarios=1 must be >= 2"),
    (["--batch", "9", "--pool", "3"], "--batch=9 must be <= --pool=3"),
    (["--learners", "ppo"], "--learners=['ppo']: allowed ['sysid', 'contextual', 'teacher_student']"),
    (["--t-id", "0"], "--t-id=0.0 must be a number of seconds > 0"),
    (["--t-id", "99"], "--t-id=99.0 must be shorter than planar-stationary's episode"),
    (["--min-headroom", "0.5"], "no identified cell"),
])
def test_bad_input_refused_at_the_door(tmp_path, monkeypatch, capsys, extra, message):
    monkeypatch.setattr(learners, "learn_cell", lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran")))
    (tmp_path / "cells").mkdir()
    (tmp_path / "cells" / CELL.name).write_text(CELL.read_text())
    base = ["learn", "--robots", "planar", "--families", "stationary", "--min-headroom", "-1", "--quiet",
            "--cells", str(tmp_path), "--out", str(tmp_path / "o")]
    assert cli.main([*base, *extra]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
