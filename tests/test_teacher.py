"""tt-headroom learn's teacher_student (studies/headroom/teacher.py, issue 22 part 3): the "mlp" gain map
against an independent torch forward pass, the privileged context, the teacher env's episode and reward
against run_switch, the student's fallback to the labels' mean, and one tiny run of sysid and
teacher_student on a copy of the committed planar cell: held-out costs equal to an independent re-run with
the stored gain map, exact episode counts, no held-out seed among the teacher's or the student's scenarios,
the budget-matched constant shared with sysid, the report's row; bad settings refused at the door."""

from __future__ import annotations

import dataclasses
import json
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

from studies.headroom import cells, cli, learners, teacher
from studies.headroom.switch import CellContext, GainMap, SwitchTask, run_switch

ROOT = Path(__file__).resolve().parents[1]
CELL = ROOT / "results" / "headroom" / "cells" / "planar-stationary.json"
# sysid: 4 labels x (1 probe + 8 trials x 1 replica) = 36 episodes; teacher_student: 30 + 6, the same.
M, TRIALS, POOL = 4, 8, 3
TEACHER, ROLLOUT, STUDENT = 30, 10, 6
TINY = ["--robots", "planar", "--families", "stationary", "--min-headroom", "-1", "--seeds", "0",
        "--label-scenarios", str(M), "--label-replicas", "1", "--label-trials", str(TRIALS), "--pool", str(POOL),
        "--batch", "2", "--generations", "1", "--student-scenarios", str(STUDENT), "--teacher-rollout", str(ROLLOUT),
        "--quiet"]


# ------------------------------------------------------------------ pure parts
def test_mlp_gain_map_equals_an_independent_torch_forward():
    torch.manual_seed(3)
    net = torch.nn.Sequential(torch.nn.Linear(8, 32), torch.nn.Tanh(), torch.nn.Linear(32, 32), torch.nn.Tanh(),
                              torch.nn.Linear(32, 5)).double()
    rng = np.random.default_rng(0)
    mean, std = rng.normal(size=8), rng.uniform(0.5, 2.0, size=8)
    b = rng.normal(size=5) * 0.1
    lin = [(m.weight.detach().numpy(), m.bias.detach().numpy()) for m in net if isinstance(m, torch.nn.Linear)]
    wide = (-1e9,) * 8, (1e9,) * 8
    g = teacher.mlp_gain_map(lin, b, (-9.0,) * 5, (9.0,) * 5, mean, std, *wide)
    for phi in rng.normal(size=(5, 8)):
        z = torch.as_tensor((phi - mean) / std)
        assert np.allclose(g(phi), b + net(z).detach().numpy(), rtol=0, atol=1e-12)
    # Clipped to the training range of z and to the gains' box, like the other maps.
    tight = teacher.mlp_gain_map(lin, b, (-0.01,) * 5, (0.01,) * 5, mean, std, (-1.0,) * 8, (1.0,) * 8)
    far = mean + 50 * std
    want = np.clip(b + net(torch.ones(8, dtype=torch.float64)).detach().numpy(), -0.01, 0.01)
    assert np.allclose(tight(far), want, rtol=0, atol=1e-12)
    # Picklable (pool workers) and read back from a learner file's JSON.
    assert pickle.loads(pickle.dumps(g)) == g
    back = GainMap.of(json.loads(json.dumps(dataclasses.asdict(g))))
    assert back == g and np.array_equal(back(far), g(far))


def test_privileged_context_reads_the_scenario_without_the_bias():
    sc = {"name": "x", "stiffness": 1e4, "sensor_bias": 0.3, "friction": 0.1, "desired_force": 10.0,
          "grooves": [{"start": 0.1, "end": 0.2, "depth": 0.001, "edge": 0.003},
                      {"start": 0.3, "end": 0.5, "depth": 0.003, "edge": 0.005}],
          "stiffness_patches": [{"start": 0.0, "end": 0.1, "stiffness": 1e3, "blend": 0.01}],
          "force_steps": []}
    names, values = teacher.privileged_context(sc)
    ctx = dict(zip(names, values, strict=True))
    assert not any("bias" in n or n == "name" for n in names)
    assert ctx["log10_stiffness"] == 4.0 and ctx["friction"] == 0.1 and ctx["log10_desired_force"] == 1.0
    assert ctx["grooves.count"] == 2 and ctx["grooves.mean_depth"] == pytest.approx(0.002)
    assert ctx["grooves.min_depth"] == 0.001 and ctx["grooves.max_depth"] == 0.003
    assert ctx["stiffness_patches.max_stiffness"] == 3.0  # log10
    assert ctx["force_steps.count"] == 0 and ctx["force_steps.mean_force"] == 0.0
    with pytest.raises(ValueError, match="privileged context"):
        teacher.contexts([sc, {"stiffness": 1.0}])


def test_student_keeps_the_mean_where_phi_does_not_explain_the_labels():
    rng = np.random.default_rng(1)
    phis = rng.normal(size=(200, 8))
    noise = 0.3 + 0.05 * rng.normal(size=(200, 5))
    g, info = teacher.fit_student(phis, noise, seed=0)
    assert info["chosen"] == "mean" and g.kind == "fixed"
    assert np.allclose(g(phis[0]), noise.mean(axis=0))
    assert info["mean_validation_mse"] <= info["best_mlp_validation_mse"]
    assert info["n_train"] + info["n_validation"] == 200
    smooth = 0.3 * np.tanh(phis[:, :1]) * np.ones((1, 5)) + 0.1 * phis[:, 1:2] ** 2  # phi does explain these
    g, info = teacher.fit_student(phis, smooth, seed=0)
    assert info["chosen"].startswith("mlp") and g.kind == "mlp"
    assert info["validation_mse"] < 0.5 * info["mean_validation_mse"]


@pytest.fixture(scope="module")
def ctx() -> CellContext:
    return CellContext.of(json.loads(CELL.read_text()), 1.0)


def _spec(ctx: CellContext, n: int, cap: float = 1e9) -> tuple[teacher.TeacherSpec, list[int], list[dict]]:
    seeds = ctx.training_stream(0, n, offset=500)
    scen = ctx.scenarios_of(seeds)
    _, raw = teacher.contexts(scen)
    ls = learners.LearnSettings(1.0, (0,), ("teacher_student",), 2, 1, 1, 1, 1, 1, 0.1)
    spec = teacher.teacher_specs(ctx, ls, seeds, scen, raw, 1)[0]
    return dataclasses.replace(spec, cap=cap), seeds, scen


def test_teacher_env_episode_is_run_switch_and_its_reward_the_cost(ctx):
    spec, seeds, scen = _spec(ctx, 2)
    env = teacher.TeacherEnv(spec)
    n = len(ctx.names)
    box = (-ctx.decades,) * n, (ctx.decades,) * n
    obs, _ = env.reset(seed=123)
    assert np.array_equal(obs, np.asarray(spec.contexts[0], dtype=np.float32))
    _, r, term, trunc, info = env.step(np.zeros(n, dtype=np.float32))
    own = run_switch(SwitchTask(ctx.cell.env_id, ctx.key, tuple(ctx.x_best), GainMap("fixed", tuple(ctx.x_best), *box),
                                seeds[0], tuple(sorted(scen[0].items()))))
    assert info["cost"] == own.cost and info["x"] == list(ctx.x_best)  # a = 0: the best constant, exactly
    assert r == -own.cost / spec.scale and term and not trunc
    assert spec.scale == ctx.doc["laws"][ctx.law]["training_objective"]
    env.reset()
    a = np.array([1.0, -0.5, 0.25, 0.0, 3.0], dtype=np.float32)  # 3 is clipped to 1
    _, r, *_, info = env.step(a)
    x = np.clip(ctx.x_best + spec.span * np.clip(a.astype(float), -1, 1), -ctx.decades, ctx.decades)
    own = run_switch(SwitchTask(ctx.cell.env_id, ctx.key, tuple(ctx.x_best), GainMap("fixed", tuple(x), *box),
                                seeds[1], tuple(sorted(scen[1].items()))))
    assert info["x"] == x.tolist() and info["cost"] == own.cost and r == -own.cost / spec.scale
    env.reset()  # past the last scenario: a vector env's reset after the final episode, never stepped
    with pytest.raises(RuntimeError, match="all 2 training scenarios are used"):
        env.step(np.zeros(n))
    capped, _, _ = _spec(ctx, 1, cap=1e-6)  # a cap below any cost: the reward is the floor
    env = teacher.TeacherEnv(capped)
    env.reset()
    _, r, *_, info = env.step(np.zeros(n))
    assert info["cost"] > 1e-6 and r == -1e-6 / capped.scale


def test_envs_split_a_rollout_evenly():
    assert [teacher.n_envs_for(100, w) for w in (1, 2, 3, 4, 6, 16)] == [1, 2, 2, 4, 5, 10]


# ------------------------------------------------------------------ one tiny run
@pytest.fixture(scope="module")
def run(tmp_path_factory) -> tuple[Path, Path, dict]:
    d = tmp_path_factory.mktemp("teach")
    (d / "cells").mkdir()
    (d / "cells" / CELL.name).write_text(CELL.read_text())
    out = d / "identification"
    # Two workers: the teacher's envs run in SB3's SubprocVecEnv, the probes and held-out episodes in the pool.
    assert cli.main(["learn", *TINY, "--learners", "sysid", "teacher_student", "--workers", "2", "--cells", str(d),
                     "--out", str(out)]) == 0
    return d, out, json.loads((out / "learners" / CELL.name).read_text())


def test_heldout_costs_equal_an_independent_rerun_of_the_stored_map(run, ctx):
    _, _, rec = run
    r = rec["learners"]["teacher_student"]["0"]
    gmap = GainMap.of(r["gain_map"])
    assert gmap.kind in ("mlp", "fixed") and (gmap.kind == "fixed") == (r["fit"]["chosen"] == "mean")
    for i in (0, 7, 19):
        task = SwitchTask(ctx.cell.env_id, ctx.key, tuple(rec["best_constant_log10"]), gmap,
                          ctx.settings.eval_seed + i, cells._scenario_items(ctx.cell, i))
        res = run_switch(task)
        assert res.cost == r["heldout_costs"][i] and list(res.x1) == r["heldout_x1"][i]
        # The teacher's held-out score (privileged gains, scored only) likewise.
        box = (-ctx.decades,) * len(ctx.names), (ctx.decades,) * len(ctx.names)
        t = dataclasses.replace(task, gmap=GainMap("fixed", tuple(r["teacher"]["heldout_x"][i]), *box))
        assert run_switch(t).cost == r["teacher"]["heldout_costs"][i]
    # The first action is the constant's: the held-out features are those of the best constant's first step.
    probe = run_switch(dataclasses.replace(task, gmap=None))
    assert list(probe.phi) == r["heldout_phi"][19]


def test_episodes_counted_and_no_heldout_seed(run, ctx):
    _, _, rec = run
    r = rec["learners"]["teacher_student"]["0"]
    s = rec["learners"]["sysid"]["0"]
    assert r["episodes"] == TEACHER + STUDENT == s["episodes"] == M * (1 + TRIALS)
    assert len(r["teacher_seeds"]) == TEACHER and len(r["student_seeds"]) == STUDENT == len(r["labels"])
    curve = r["teacher"]["curve"]
    assert [c["episodes"] for c in curve] == list(range(ROLLOUT, TEACHER + 1, ROLLOUT))
    assert r["settings"]["teacher_episodes"] == TEACHER  # the default: sysid's budget minus the probes
    assert r["teacher"]["n_envs"] == 2 and r["teacher"]["n_steps"] == ROLLOUT // 2
    bad = ctx.cell.forbidden_seeds(ctx.settings.eval_seed)
    mine = set(r["teacher_seeds"]) | set(r["student_seeds"])
    assert len(mine) == TEACHER + STUDENT and not mine & bad
    assert not mine & set(s["training_seeds"])
    assert not mine & set(ctx.training_stream(0, POOL, offset=M))  # contextual's pool
    # The budget-matched constant of the same count is sysid's, shared rather than searched again.
    bm = rec["budget_matched"]
    assert bm["teacher_student"]["shared_from"] == "sysid"
    assert bm["teacher_student"]["heldout_costs"] == bm["sysid"]["heldout_costs"]


def test_report_row(run):
    d, out, rec = run
    assert cli.main(["identify-report", "--cells", str(d), "--out", str(out)]) == 0
    row = json.loads((out / "summary.json").read_text())[0]
    e = row["learners"]["teacher_student"]
    assert {"seeds", "mean", "rel_change_ci95", "episodes", "teacher_mean", "student_chosen"} <= set(e)
    n = row["n_oracle"]
    r = rec["learners"]["teacher_student"]["0"]
    assert e["mean"] == pytest.approx(np.mean(r["heldout_costs"][:n]))
    assert e["teacher_mean"] == pytest.approx(np.mean(r["teacher"]["heldout_costs"][:n]))
    assert e["episodes"] == TEACHER + STUDENT and e["budget_matched_shared_from"] == "sysid"
    md = (out / "identification.md").read_text()
    assert "| teacher_student |" in md and "teacher_student's teacher" in md
    assert (out / "gains.png").is_file()


@pytest.mark.parametrize(("extra", "message"), [
    (["--teacher-episodes", "45", "--teacher-rollout", "10"],
     "--teacher-episodes=45 must be a multiple of --teacher-rollout=10"),
    (["--teacher-rollout", "1"], "--teacher-rollout=1 must be an integer >= 2"),
    (["--student-scenarios", "3"], "--student-scenarios=3 must be an integer >= 4"),
    (["--teacher-span", "0"], "--teacher-span=0.0 must be a number of decades > 0"),
    (["--teacher-span", "nan"], "--teacher-span=nan must be a number of decades > 0"),
    (["--label-scenarios", "2", "--label-trials", "1", "--label-replicas", "1"],
     "--teacher-episodes=-196 must be an integer >= 1 (default: the sysid budget minus --student-scenarios)"),
])
def test_bad_teacher_settings_refused_at_the_door(tmp_path, monkeypatch, capsys, extra, message):
    monkeypatch.setattr(learners, "learn_cell", lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran")))
    (tmp_path / "cells").mkdir()
    (tmp_path / "cells" / CELL.name).write_text(CELL.read_text())
    base = ["learn", "--robots", "planar", "--families", "stationary", "--min-headroom", "-1", "--quiet",
            "--learners", "teacher_student", "--cells", str(tmp_path), "--out", str(tmp_path / "o")]
    assert cli.main([*base, *extra]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
