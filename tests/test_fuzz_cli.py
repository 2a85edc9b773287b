"""Table-driven fuzz of the command lines: every bad argument, output folder and input file fails
before the first episode, on one line of stderr, with exit code 2 and no traceback; ``--resume``
falls back past a damaged latest checkpoint to the newest intact one and says which it took.

Episodes are forbidden in these tests (the runners are replaced by ones that fail the test), so a
check that only happens after an episode has run shows up as a failure here.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml

import baselines.evaluate as evaluate
import baselines.heldout as heldout_mod
from agents import train as train_mod
from agents.checkpoints import latest_checkpoint
from agents.config import ConfigError, load_config, yaml_dump
from baselines.cli import OutputDirError, check_output_dir

REPO = Path(__file__).resolve().parents[1]
MODELS = REPO / "models"
CONFIG = REPO / "configs" / "train" / "puma_gains.yaml"


@pytest.fixture
def no_episodes(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("an episode ran before the inputs were checked")

    monkeypatch.setattr(evaluate, "run_suite", forbidden)
    monkeypatch.setattr(heldout_mod, "run_heldout", forbidden)
    monkeypatch.setattr(heldout_mod, "run_episode", forbidden)


def one_line_exit_2(capsys, rc: int, prog: str, *names: str) -> str:
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and err.startswith(f"{prog}: ") and "Traceback" not in err, err
    for name in names:
        assert name in err, (name, err)
    return err


@pytest.fixture
def files(tmp_path):
    """Damaged and foreign inputs, made once per test in tmp_path."""
    f = tmp_path / "a_file"
    f.write_text("x")
    run = tmp_path / "run"
    shutil.copytree(MODELS / "puma_gains", run)
    foreign_vn = tmp_path / "foreign_vn"
    shutil.copytree(MODELS / "puma_gains", foreign_vn)
    shutil.copy(MODELS / "planar_gains" / "vecnormalize.pkl", foreign_vn / "vecnormalize.pkl")
    truncated = tmp_path / "truncated"
    shutil.copytree(MODELS / "puma_gains", truncated)
    data = (truncated / "model.zip").read_bytes()
    (truncated / "model.zip").write_bytes(data[: len(data) // 2])
    empty_vn = tmp_path / "empty_vn"
    shutil.copytree(MODELS / "puma_gains", empty_vn)
    (empty_vn / "vecnormalize.pkl").write_bytes(b"")
    gains = yaml.safe_load((MODELS / "tuned" / "puma.yaml").read_text())
    del gains["gains"]["ki"]
    partial = tmp_path / "partial.yaml"
    partial.write_text(yaml.safe_dump(gains))
    return {"file": f, "run": run, "foreign_vn": foreign_vn, "truncated": truncated, "empty_vn": empty_vn,
            "partial": partial, "tmp": tmp_path}


HELDOUT = ["--suite", "heldout-puma"]
EVAL_CASES = [
    # (argv with {placeholders}, names the message must contain)
    (["--suite", "puma", "--out", "{file}"], ["--out", "is a file"]),
    (["--suite", "puma", "--out", "{file}/sub/dir"], ["--out", "cannot be created", "a_file"]),
    ([*HELDOUT, "--out", "{file}"], ["--out", "is a file"]),
    ([*HELDOUT, "--out", "{file}/x"], ["--out", "a_file"]),
    (["--suite", "all", "--out", "{file}"], ["--out"]),
    (["--suite", "puma", "--seed", "-1"], ["--seed", "-1"]),
    (["--suite", "puma", "--seed", "x"], ["--seed", "'x'"]),
    (["--suite", "puma", "--episode-length", "abc"], ["--episode-length", "'abc'"]),
    (["--suite", "puma", "--episode-length", "nan", "--out", "{tmp}/o"], ["episode_length=nan"]),
    (["--suite", "puma", "--episode-length", "-1", "--out", "{tmp}/o"], ["episode_length=-1"]),
    ([*HELDOUT, "--episode-length", "inf", "--out", "{tmp}/o"], ["episode_length=inf"]),
    (["--suite", "puma", "--cases", "zz", "--out", "{tmp}/o"], ["'zz'"]),
    (["--suite", "nope", "--out", "{tmp}/o"], ["no suite 'nope'"]),
    (["--suite", "puma", "--config-dir", "{tmp}/nowhere"], ["--config-dir"]),
    ([*HELDOUT, "--scenarios", "0", "--out", "{tmp}/o"], ["--scenarios 0"]),
    ([*HELDOUT, "--cases", "nope", "--out", "{tmp}/o"], ["'nope'"]),
    ([*HELDOUT, "--heldout-file", "{tmp}/missing.yaml", "--out", "{tmp}/o"], ["missing.yaml"]),
    ([*HELDOUT, "--heldout-file", "{file}", "--out", "{tmp}/o"], ["a_file"]),
    ([*HELDOUT, "--gains", "{tmp}/missing.yaml", "--out", "{tmp}/o"], ["missing.yaml", "does not exist"]),
    ([*HELDOUT, "--gains", "{partial}", "--out", "{tmp}/o"], ["partial.yaml", "['ki']", "missing", "nominal"]),
    ([*HELDOUT, "--gains", str(MODELS / "tuned" / "planar.yaml"), "--out", "{tmp}/o"], ["planar"]),
    ([*HELDOUT, "--policy", "{foreign_vn}", "--out", "{tmp}/o"], ["vecnormalize.pkl", "(38,)", "(65,)"]),
    ([*HELDOUT, "--policy", "{truncated}", "--out", "{tmp}/o"], ["model.zip", "truncated"]),
    ([*HELDOUT, "--policy", "{empty_vn}", "--out", "{tmp}/o"], ["vecnormalize.pkl", "empty"]),
    ([*HELDOUT, "--policy", str(MODELS / "planar_gains"), "--out", "{tmp}/o"], ["TargetTrack-Planar-v0"]),
    ([*HELDOUT, "--policy", "{tmp}/nothing", "--out", "{tmp}/o"], ["does not exist"]),
    ([*HELDOUT, "--policy", "{run}", "--episode-length", "1", "--out", "{tmp}/o"], ["episode_length"]),
    ([*HELDOUT, "--video", "--out", "{tmp}/o"], ["--video"]),
    (["--suite", "puma", "--gains", "x.yaml"], ["--gains", "held-out suite"]),
    (["--suite", "puma", "--bogus"], ["unrecognized arguments: --bogus"]),
]


@pytest.mark.parametrize("argv, names", EVAL_CASES, ids=lambda v: " ".join(v) if isinstance(v, list) and
                         v and v[0].startswith("--") else None)
def test_tt_eval_refuses_bad_input_before_any_episode(no_episodes, files, capsys, argv, names):
    argv = [a.format(**files) for a in argv]
    try:
        rc = evaluate.main(argv)
    except SystemExit as exc:   # argparse's own errors: one line too (OneLineArgumentParser)
        rc = exc.code
    one_line_exit_2(capsys, rc, "tt-eval", *names)
    assert not (files["tmp"] / "o").exists()   # nothing written either


@pytest.mark.parametrize("how", ["access", "mkstemp"])
def test_a_read_only_output_folder_is_refused(no_episodes, tmp_path, capsys, monkeypatch, how):
    """Read-only as the checks see it. CI runs as root, where a chmod'ed folder stays writable, so the
    two probes are made to fail instead: os.access, and creating a file in the folder."""
    ro = tmp_path / "ro"
    ro.mkdir()
    if how == "access":
        monkeypatch.setattr("baselines.cli.os.access", lambda p, mode: Path(p) != ro)
    else:
        def refuse(*args, **kwargs):
            raise PermissionError(13, "Permission denied")

        monkeypatch.setattr("baselines.cli.tempfile.mkstemp", refuse)
    with pytest.raises(OutputDirError, match="not writable"):
        check_output_dir(ro / "out")
    rc = evaluate.main(["--suite", "puma", "--out", str(ro / "out")])
    one_line_exit_2(capsys, rc, "tt-eval", "not writable", str(ro))
    rc = evaluate.main([*HELDOUT, "--out", str(ro / "out")])
    one_line_exit_2(capsys, rc, "tt-eval", "not writable")


def test_the_make_eval_inputs_pass_their_checks(no_episodes, capsys):
    """make eval's commands get past every input check (and stop at the first episode, forbidden here)."""
    for policy, gains in (("puma_gains", "puma.yaml"), ("puma_residual", "puma_budget1332.yaml"),
                          ("planar_gains", "planar.yaml"), ("stewart_gains", "stewart.yaml")):
        robot = policy.split("_")[0]
        with pytest.raises(AssertionError, match="an episode ran"):
            evaluate.main(["--suite", f"heldout-{robot}", "--policy", str(MODELS / policy),
                           "--gains", str(MODELS / "tuned" / gains), "--out", "/tmp/unused-tt-eval-out"])
    with pytest.raises(AssertionError, match="an episode ran"):
        evaluate.main(["--suite", "all", "--out", "/tmp/unused-tt-eval-out"])


# ------------------------------------------------------------------ tt-train
def train_args(tmp: Path, *extra: str) -> list[str]:
    return ["--config", str(CONFIG), "--timesteps", "128", "--n-envs", "1", "--quiet", *extra]


@pytest.mark.parametrize("extra, names", [
    (["--out", "{file}"], ["--out", "is a file"]),
    (["--out", "{file}/run"], ["--out", "cannot be created"]),
    (["--out", "{tmp}/r", "--set", "eval.heldout=pumaa"], ["eval.heldout='pumaa'", "no held-out set"]),
    (["--out", "{tmp}/r", "--set", "eval.heldout=planar"], ["held-out set of TargetTrack-Planar-v0"]),
    (["--out", "{tmp}/r", "--set", "hyperparameters.gamma=7"], ["gamma=7"]),
    (["--out", "{tmp}/r", "--env-kwargs", "randomize={{desired_force: [1, 99]}}"], ["desired_force=99",
                                                                                   "force_limit"]),
    (["--out", "{tmp}/r", "--timesteps", "x"], ["--timesteps", "'x'"]),
    (["--out", "{tmp}/r", "--resume"], ["no complete checkpoint"]),
])
def test_tt_train_refuses_bad_input_before_training(files, capsys, monkeypatch, extra, names):
    monkeypatch.setattr(train_mod, "build_training_env", lambda *a, **k: pytest.fail("training started"))
    argv = train_args(files["tmp"], *[a.format(**files) for a in extra])
    try:
        rc = train_mod.main(argv)
    except SystemExit as exc:
        rc = exc.code
    one_line_exit_2(capsys, rc, "tt-train", *names)


def _checkpoint(ckpt: Path, steps: int, src: Path = MODELS / "puma_gains") -> None:
    ckpt.mkdir(parents=True, exist_ok=True)
    shutil.copy(src / "model.zip", ckpt / f"model_{steps}_steps.zip")
    shutil.copy(src / "vecnormalize.pkl", ckpt / f"vecnormalize_{steps}_steps.pkl")
    (ckpt / f"state_{steps}_steps.json").write_text(json.dumps({"episodes": steps, "num_timesteps": steps}))


def test_resume_falls_back_to_the_newest_intact_checkpoint_and_says_which(tmp_path, capsys):
    cfg = load_config(CONFIG)
    out = tmp_path / "run"
    ckpt = out / "checkpoints"
    for steps in (64, 128, 192, 256):
        _checkpoint(ckpt, steps)
    zip192 = ckpt / "model_192_steps.zip"
    zip192.write_bytes(zip192.read_bytes()[:1000])              # truncated latest-but-one model
    (ckpt / "vecnormalize_256_steps.pkl").write_bytes(b"")      # empty latest VecNormalize
    (out / "config.yaml").write_text(yaml_dump(cfg))
    skipped: list = []
    found = latest_checkpoint(ckpt, verify=True, need_vecnormalize=True, skipped=skipped)
    assert found.steps == 128 and [s for s, _ in skipped] == [256, 192]
    assert "empty" in skipped[0][1] and "model_192_steps.zip" in skipped[1][1]
    assert latest_checkpoint(ckpt).steps == 256   # without verify: the old behaviour (file presence only)
    got = train_mod.prepare_out_dir(out, cfg, resume=True, overwrite=False)
    assert got.steps == 128
    err = capsys.readouterr().err
    assert "skipped the checkpoint at 256 timesteps" in err and "skipped the checkpoint at 192 timesteps" in err
    assert "continuing from the checkpoint at 128 timesteps" in err


def test_resume_refuses_a_checkpoint_of_another_robot(tmp_path, capsys, monkeypatch):
    cfg = load_config(CONFIG)
    out = tmp_path / "run"
    _checkpoint(out / "checkpoints", 64)
    shutil.copy(MODELS / "planar_gains" / "vecnormalize.pkl", out / "checkpoints" / "vecnormalize_64_steps.pkl")
    (out / "config.yaml").write_text(yaml_dump(cfg))
    with pytest.raises(ConfigError, match=r"vecnormalize_64_steps.pkl normalises observations of shape \(38,\)"):
        train_mod.prepare_out_dir(out, cfg, resume=True, overwrite=False)
    _checkpoint(out / "checkpoints", 64, MODELS / "planar_gains")
    with pytest.raises(ConfigError, match=r"model_64_steps.zip has an observation_space of shape \(38,\)"):
        train_mod.prepare_out_dir(out, cfg, resume=True, overwrite=False)
    monkeypatch.setattr(train_mod, "build_training_env", lambda *a, **k: pytest.fail("training started"))
    rc = train_mod.main(["--config", str(CONFIG), "--out", str(out), "--resume", "--quiet"])
    one_line_exit_2(capsys, rc, "tt-train", "another run or robot")
