"""``tt-train``: train an SB3 agent (PPO or SAC) on a tt_envs env from a YAML config.

    tt-train --config configs/train/puma_gains.yaml                 # -> runs/puma_gains/
    tt-train --config configs/train/puma_gains.yaml --resume        # continue from the last checkpoint
    tt-train --config C.yaml --timesteps 2000 --n-envs 1 --env-kwargs episode_length=1.0 --out /tmp/r

The out dir (default ``runs/NAME``) gets ``config.yaml`` (resolved config), ``model.zip`` (the final
model), ``vecnormalize.pkl``, ``checkpoints/``, ``tb/`` (TensorBoard), ``eval/evaluations.npz`` and
``train_summary.json`` (timesteps, finished training episodes, wall time, final held-out cost).

Why the final model and not the best one: the held-out scenarios are the test set of the comparison
with the paper's gains and with ``tt-tune``; picking the checkpoint with the best held-out score
would tune on the test set and bias that comparison. The periodic held-out evaluations are logged
only (a learning curve). Training scenarios come from ``randomize`` with worker ``i`` seeded
``seed + i``; the held-out set is never trained on.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from agents.config import ConfigError, algorithm_class, cli_overrides, load_config, resolve_policy_kwargs, yaml_dump
from baselines.cli import OneLineArgumentParser, OutputDirError, check_output_dir, fail
from baselines.io import atomic_write_json, atomic_write_text

OFF_POLICY = ("SAC",)
#: Run files ``--overwrite`` removes (nothing else in the out dir is touched).
RUN_FILES = ("config.yaml", "model.zip", "vecnormalize.pkl", "train_summary.json")
RUN_DIRS = ("checkpoints", "tb", "eval")


def build_parser() -> argparse.ArgumentParser:
    p = OneLineArgumentParser(prog="tt-train", description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--config", type=Path, required=True, help="training config YAML (configs/train/NAME.yaml)")
    p.add_argument("--timesteps", type=int, default=None, help="override total_timesteps")
    p.add_argument("--n-envs", type=int, default=None, help="override n_envs")
    p.add_argument("--seed", type=int, default=None, help="override seed")
    p.add_argument("--out", type=Path, default=None, help="output dir (default: runs/NAME)")
    p.add_argument("--env-kwargs", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   help="override env keywords (values are YAML), e.g. episode_length=1.0")
    p.add_argument("--set", nargs="+", action="extend", default=[], metavar="KEY=VALUE", dest="sets",
                   help="override any config key, dotted, e.g. hyperparameters.learning_rate=1e-3")
    p.add_argument("--resume", action="store_true", help="continue from the latest checkpoint in OUT/checkpoints")
    p.add_argument("--overwrite", action="store_true", help="delete an earlier run's files in OUT first")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no SB3 log output")
    return p


def resolve_config(args: argparse.Namespace) -> dict[str, Any]:
    cfg = load_config(args.config, cli_overrides(args.sets, args.env_kwargs, total_timesteps=args.timesteps,
                                                 n_envs=args.n_envs, seed=args.seed))
    # Checked here, not in the config reader: tt-tune reads the same configs and builds no vector env.
    if cfg["vec_env"] == "batched" and cfg["env_kwargs"].get("inner_loop") == "python":
        raise ConfigError(f"{args.config}: vec_env='batched' batches the compiled step; env_kwargs.inner_loop="
                          "'python' needs vec_env: dummy or subproc (--set vec_env=dummy)")
    return cfg


def _comparable(cfg: dict[str, Any]) -> dict[str, Any]:
    """A config without the keys a resume may change (how long, and the tune defaults)."""
    return {k: v for k, v in cfg.items() if k not in ("total_timesteps", "tune")}


def prepare_out_dir(out: Path, cfg: dict[str, Any], *, resume: bool, overwrite: bool):
    from agents.checkpoints import latest_checkpoint
    from agents.config import read_yaml, validate

    ckpt = None
    if resume:
        skipped: list[tuple[int, str]] = []
        ckpt = latest_checkpoint(out / "checkpoints", verify=True, need_vecnormalize=cfg["normalize"] is not False,
                                 skipped=skipped)
        passed_over = "; ".join(f"skipped the checkpoint at {steps} timesteps: {why}" for steps, why in skipped)
        if ckpt is None:
            raise ConfigError(f"--resume: no complete checkpoint (model, statistics and state intact) in "
                              f"{out / 'checkpoints'}" + (f" ({passed_over})" if passed_over else ""))
        saved = out / "config.yaml"
        if saved.is_file() and _comparable(validate(read_yaml(saved), check_env=False)) != _comparable(cfg):
            raise ConfigError(f"--resume: the config differs from the run's {saved} in more than total_timesteps; "
                              "resume with the same config (or train into another --out)")
        if ckpt.steps >= cfg["total_timesteps"]:
            raise ConfigError(f"--resume: the latest checkpoint has {ckpt.steps} timesteps, already >= "
                              f"total_timesteps={cfg['total_timesteps']}; raise --timesteps to train longer")
        check_checkpoint_matches(cfg, ckpt)
        # Said only once every check passed, so a refused resume stays one line.
        for steps, why in skipped:
            print(f"tt-train: --resume: skipped the checkpoint at {steps} timesteps: {why}", file=sys.stderr)
        print(f"tt-train: --resume: continuing from the checkpoint at {ckpt.steps} timesteps ({ckpt.model})",
              file=sys.stderr)
    elif any((out / f).exists() for f in (*RUN_FILES, *RUN_DIRS)):
        if not overwrite:
            raise ConfigError(f"{out} already holds a run; use --resume to continue it, --overwrite to replace it, "
                              "or another --out")
        for f in RUN_FILES:
            (out / f).unlink(missing_ok=True)
        for d in RUN_DIRS:
            shutil.rmtree(out / d, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    return ckpt


def check_checkpoint_matches(cfg: dict[str, Any], ckpt) -> None:
    """The checkpoint's model and VecNormalize act on this config's env (shapes), before any worker starts."""
    import gymnasium as gym

    import tt_envs  # noqa: F401
    from agents.checkpoints import load_vecnormalize, model_space_shapes, vecnormalize_obs_shape

    env = gym.make(cfg["env_id"], **cfg["env_kwargs"])
    try:
        ours = {"observation_space": tuple(env.observation_space.shape), "action_space": tuple(env.action_space.shape)}
    finally:
        env.close()
    for what, shape in model_space_shapes(ckpt.model).items():
        if shape is not None and shape != ours[what]:
            raise ConfigError(f"--resume: {ckpt.model} has an {what} of shape {shape}, the config's env "
                              f"{cfg['env_id']} has {ours[what]}: a checkpoint of another run or robot")
    if ckpt.vecnormalize is not None:
        shape = vecnormalize_obs_shape(load_vecnormalize(ckpt.vecnormalize))
        if shape is not None and shape != ours["observation_space"]:
            raise ConfigError(f"--resume: {ckpt.vecnormalize} normalises observations of shape {shape}, the config's "
                              f"env has {ours['observation_space']}: statistics of another run or robot")


def build_training_env(cfg: dict[str, Any], ckpt) -> Any:
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.envs import make_vec_env
    from tt_envs.wrappers import EnvFactory

    venv = make_vec_env([EnvFactory(cfg["env_id"], cfg["env_kwargs"]) for _ in range(cfg["n_envs"])],
                        reward_floor=cfg["reward_floor"], reward_cap=cfg["reward_cap"], kind=cfg["vec_env"])
    if cfg["normalize"] is False:
        return venv
    if ckpt is not None and ckpt.vecnormalize is not None:
        venv = VecNormalize.load(str(ckpt.vecnormalize), venv)
        venv.training = True
        return venv
    return VecNormalize(venv, **cfg["normalize"])


def build_eval_env(cfg: dict[str, Any], heldout_set) -> Any:
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.envs import heldout_env_kwargs, make_vec_env
    from tt_envs.wrappers import EnvFactory

    kw = heldout_env_kwargs(cfg["env_id"], cfg["env_kwargs"], heldout_set.env_kwargs)
    venv = make_vec_env([EnvFactory(cfg["env_id"], kw, heldout_set.scenarios)], subprocess=False)
    if cfg["normalize"] is False:
        return venv
    # Statistics are copied from the training env before every evaluation; never updated here.
    return VecNormalize(venv, training=False, **{**cfg["normalize"], "norm_reward": False})


def new_model(cfg: dict[str, Any], venv: Any, *, tensorboard_log: str | None = None, verbose: int = 0) -> Any:
    """The config's untrained SB3 model on ``venv``, started safe (``agents.safe_start``)."""
    from agents.safe_start import safe_start

    model = algorithm_class(cfg["algorithm"])(
        cfg["policy"], venv, seed=cfg["seed"], tensorboard_log=tensorboard_log, verbose=verbose, device="cpu",
        policy_kwargs=resolve_policy_kwargs(cfg["policy_kwargs"]), **cfg["hyperparameters"])
    safe_start(model, cfg["policy_kwargs"].get("log_std_init"))
    return model


def untrained_policy(cfg: dict[str, Any]) -> Any:
    """The config's policy before any training, as a :class:`agents.policy.TrainedPolicy` (fresh observation
    statistics): what the learning curves' first point evaluates."""
    from agents.policy import TrainedPolicy

    venv = build_training_env(cfg, None)
    if cfg["normalize"] is not False:
        venv.training = False
    return TrainedPolicy(new_model(cfg, venv), venv if cfg["normalize"] is not False else None, cfg,
                         Path(f"untrained:{cfg['name']}"))


def train(cfg: dict[str, Any], out: Path, *, resume: bool = False, overwrite: bool = False,
          quiet: bool = False) -> dict[str, Any]:
    """Run (or resume) one training run into ``out``; returns the summary written to train_summary.json."""
    t_wall0 = time.perf_counter()
    check_output_dir(out)  # an --out into or under a file, or read-only, fails now, not after training
    heldout_set = None
    if cfg["eval"] is not None:  # checked before anything in OUT is touched
        from agents.config import load_heldout_set
        from tt_envs.scenarios import ScenarioError

        try:
            heldout_set = load_heldout_set(cfg["eval"]["heldout"], cfg["env_id"])
        except ScenarioError as exc:
            raise ConfigError(f"eval.heldout={cfg['eval']['heldout']!r}: {exc}") from None
    ckpt = prepare_out_dir(out, cfg, resume=resume, overwrite=overwrite)
    atomic_write_text(out / "config.yaml", "# resolved by tt-train; see agents/config.py\n" + yaml_dump(cfg))

    import torch

    from agents.callbacks import EpisodeCounter, HeldoutEval, PeriodicCheckpoint, ProgressBar, RunState
    from agents.checkpoints import save_model, save_vecnormalize

    # Small MLPs: one torch thread is fastest, and it leaves the cores to the env workers.
    torch.set_num_threads(1)
    state = RunState()
    algo = algorithm_class(cfg["algorithm"])
    venv = build_training_env(cfg, ckpt)
    tb = str(out / "tb")
    if ckpt is None:
        model = new_model(cfg, venv, tensorboard_log=tb, verbose=0 if quiet else 1)
    else:
        model = algo.load(str(ckpt.model), env=venv, device="cpu", tensorboard_log=tb, verbose=0 if quiet else 1)
        # Fresh, reproducible seeds for the continuation (torch, numpy and worker i: seed + steps + i).
        model.set_random_seed(cfg["seed"] + ckpt.steps)
        if ckpt.replay_buffer is not None and cfg["algorithm"] in OFF_POLICY:
            model.load_replay_buffer(str(ckpt.replay_buffer))
        state.restore(ckpt.state)

    checkpointer = PeriodicCheckpoint(out / "checkpoints", cfg["checkpoint_freq"], state,
                                      replay_buffer=cfg["algorithm"] in OFF_POLICY)
    checkpointer.model = model  # also set by learn(); needed if it is interrupted before its first step
    callbacks: list[Any] = [EpisodeCounter(state), checkpointer]
    evaluator = None
    if heldout_set is not None:
        evaluator = HeldoutEval(build_eval_env(cfg, heldout_set), n_eval_episodes=len(heldout_set.scenarios),
                                every=cfg["eval"]["eval_freq"], log_dir=out / "eval", verbose=0 if quiet else 1,
                                state=state, at_start=cfg["eval"]["at_start"])
        if ckpt is not None:
            evaluator.preload(ckpt.steps)
        callbacks.append(evaluator)
    if not quiet:
        callbacks.append(ProgressBar(cfg["total_timesteps"], state, desc=f"tt-train {cfg['name']}"))

    remaining = cfg["total_timesteps"] - model.num_timesteps
    state.t_start = time.perf_counter()  # wall time counts learning (and evaluations), not the set-up
    interrupted = False
    try:
        model.learn(total_timesteps=remaining, callback=callbacks, reset_num_timesteps=ckpt is None,
                    tb_log_name=cfg["name"], progress_bar=False)
    except KeyboardInterrupt:
        interrupted = True
    try:
        vn = model.get_vec_normalize_env()
        if model.num_timesteps > 0:
            checkpointer.save()  # a resumable end point, also after Ctrl-C
        if interrupted:
            print(f"tt-train: interrupted at {model.num_timesteps} timesteps; checkpoint saved, continue with "
                  "--resume", file=sys.stderr)
            raise KeyboardInterrupt
        if vn is not None:
            save_vecnormalize(vn, out / "vecnormalize.pkl")
        save_model(model, out / "model.zip")
    finally:
        venv.close()
        if evaluator is not None:
            evaluator.eval_env.close()

    summary: dict[str, Any] = {
        "name": cfg["name"], "env_id": cfg["env_id"], "algorithm": cfg["algorithm"],
        "timesteps": int(model.num_timesteps), "episodes": state.episodes,
        "safety_terminations": state.safety_terminations,
        "wall_time_s": state.wall_s(), "train_wall_time_s": state.train_wall_s(),
        "wall_time_this_process_s": time.perf_counter() - t_wall0,
        "n_envs": cfg["n_envs"], "vec_env": cfg["vec_env"], "seed": cfg["seed"], "cpu_count": os.cpu_count(),
        "resumed_from_timesteps": ckpt.steps if ckpt is not None else None,
    }
    if heldout_set is not None:
        from agents.heldout import evaluate_trained
        from agents.policy import load_trained_policy

        t0 = time.perf_counter()
        res = evaluate_trained(load_trained_policy(out), cfg["eval"]["heldout"], seed=0)
        summary["final_heldout"] = {"set": cfg["eval"]["heldout"], "mean_cost": res["mean_cost"],
                                    "std_cost": res["std_cost"], "n_scenarios": res["n_scenarios"],
                                    "n_diverged": res["n_diverged"], "eval_wall_s": time.perf_counter() - t0,
                                    "per_scenario": res["per_scenario"]}
        summary["final_heldout_mean_cost"] = res["mean_cost"]
    atomic_write_json(out / "train_summary.json", summary)
    return summary


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        cfg = resolve_config(args)
        out = args.out or Path("runs") / cfg["name"]
        summary = train(cfg, out, resume=args.resume, overwrite=args.overwrite, quiet=args.quiet)
    except (ConfigError, OutputDirError) as exc:
        return fail("tt-train", exc)
    except KeyboardInterrupt:
        return 130
    msg = (f"tt-train: {summary['name']}: {summary['timesteps']} timesteps, {summary['episodes']} episodes, "
           f"{summary['wall_time_s']:.1f} s -> {out}")
    if "final_heldout_mean_cost" in summary:
        msg += f"; held-out mean cost {summary['final_heldout_mean_cost']:.4g}"
    print(msg)
    return 0


if __name__ == "__main__":
    sys.exit(main())
