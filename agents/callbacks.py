"""SB3 callbacks of ``tt-train``: progress bar, episode count, checkpoints, held-out evaluation.

Schedules are in timesteps (``num_timesteps`` crossing a multiple of the period), not in callback
calls as SB3's own callbacks count them: a call is ``n_envs`` timesteps, and after ``--resume`` the
call counter starts again at 0 while ``num_timesteps`` goes on, so only timesteps keep the
schedule the same across ``n_envs`` and resumes.
"""

from __future__ import annotations

import copy
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy

from agents.checkpoints import save_checkpoint


@dataclass
class RunState:
    """What a run accumulates across resumes: finished training episodes, the safety terminations among
    them (an episode ended by the force limit or a diverged simulation), wall time, and the part of it
    spent on held-out evaluations (a learning curve's wall-time axis leaves that out)."""

    episodes: int = 0
    safety_terminations: int = 0
    wall_before_s: float = 0.0  # wall time of earlier processes (resumed runs)
    eval_wall_s: float = 0.0  # held-out evaluation time, all processes
    t_start: float = field(default_factory=time.perf_counter)

    def wall_s(self) -> float:
        return self.wall_before_s + time.perf_counter() - self.t_start

    def train_wall_s(self) -> float:
        return self.wall_s() - self.eval_wall_s

    def as_dict(self) -> dict[str, Any]:
        return {"episodes": self.episodes, "safety_terminations": self.safety_terminations,
                "wall_time_s": self.wall_s(), "eval_wall_s": self.eval_wall_s}

    def restore(self, saved: dict[str, Any]) -> None:
        """Continue the counts of a checkpoint's state (older checkpoints lack the newer keys)."""
        self.episodes = int(saved.get("episodes", 0))
        self.safety_terminations = int(saved.get("safety_terminations", 0))
        self.wall_before_s = float(saved.get("wall_time_s", 0.0))
        self.eval_wall_s = float(saved.get("eval_wall_s", 0.0))


def is_safety_termination(info: dict[str, Any]) -> bool:
    """The env ended this episode for safety: force limit exceeded or simulation diverged."""
    return bool(info.get("force_limit_exceeded") or info.get("diverged"))


class EpisodeCounter(BaseCallback):
    """Counts finished training episodes (every ``done``, terminated or truncated) and safety terminations."""

    def __init__(self, state: RunState):
        super().__init__()
        self.state = state

    def _on_step(self) -> bool:
        dones = self.locals["dones"]
        self.state.episodes += int(np.sum(dones))
        infos = self.locals.get("infos") or ()
        for done, info in zip(dones, infos, strict=False):
            if done and is_safety_termination(info):
                self.state.safety_terminations += 1
        return True


class ProgressBar(BaseCallback):
    """A tqdm bar over timesteps (SB3's ``progress_bar=True`` needs ``rich``, which we do not depend on)."""

    def __init__(self, total_timesteps: int, state: RunState, desc: str = "tt-train"):
        super().__init__()
        self.total = int(total_timesteps)
        self.state = state
        self.desc = desc
        self.bar = None

    def _on_training_start(self) -> None:
        import sys

        from tqdm import tqdm

        # A log file (not a terminal) gets a line every 10 s, not 10 a second.
        self.bar = tqdm(total=self.total, initial=self.model.num_timesteps, desc=self.desc, unit="step",
                        dynamic_ncols=True, mininterval=0.2 if sys.stderr.isatty() else 10.0)

    def _advance(self) -> None:
        n = self.model.num_timesteps
        if n > self.bar.total:  # the last rollout may overshoot total_timesteps
            self.bar.total = n
        self.bar.update(n - self.bar.n)

    def _on_step(self) -> bool:
        if self.bar is not None:
            self._advance()
            if self.n_calls % 16 == 0:
                self.bar.set_postfix(episodes=self.state.episodes, refresh=False)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self._advance()
            self.bar.close()
            self.bar = None


class PeriodicCheckpoint(BaseCallback):
    """Checkpoint (model, VecNormalize, replay buffer for off-policy, state) every ``every`` timesteps."""

    def __init__(self, ckpt_dir: Path, every: int, state: RunState, *, replay_buffer: bool = False):
        super().__init__()
        self.ckpt_dir = Path(ckpt_dir)
        self.every = int(every)
        self.state = state
        self.replay_buffer = replay_buffer
        self._bucket = 0

    def _on_training_start(self) -> None:
        self._bucket = self.model.num_timesteps // self.every if self.every > 0 else 0

    def save(self) -> Path:
        return save_checkpoint(self.ckpt_dir, self.model, self.model.get_vec_normalize_env(), self.state.as_dict(),
                               replay_buffer=self.replay_buffer)

    def _on_step(self) -> bool:
        if self.every > 0 and self.num_timesteps // self.every > self._bucket:
            self._bucket = self.num_timesteps // self.every
            self.save()
        return True


#: Per-evaluation records of ``evaluations.npz`` beside SB3's three arrays: the run's state then.
CURVE_FIELDS = ("episodes", "train_wall_s", "safety_terminations")


class HeldoutEval(EvalCallback):
    """SB3's ``EvalCallback`` on the held-out scenarios, every ``every`` timesteps, logging only.

    It keeps no best model on purpose: choosing the model by its held-out score would make the
    held-out set a validation set, and the final comparison on it optimistic. ``model.zip`` is the
    final model; these evaluations are a learning curve (``eval/evaluations.npz``, TensorBoard's
    ``eval/mean_reward``), written atomically and kept across ``--resume``. Beside SB3's
    ``timesteps``, ``results`` and ``ep_lengths`` the file holds, per evaluation, the training
    episodes finished, the training wall time (evaluations left out) and the safety terminations so
    far (:data:`CURVE_FIELDS`); ``at_start`` adds an evaluation of the untrained policy. Each evaluation
    reseeds the eval env with ``eval_seed`` first (runs before this change drew unseeded noise).
    """

    def __init__(self, eval_env, n_eval_episodes: int, every: int, log_dir: Path, verbose: int = 0,
                 *, state: RunState | None = None, at_start: bool = False, eval_seed: int = 0):
        super().__init__(eval_env, n_eval_episodes=n_eval_episodes, eval_freq=1, log_path=None,
                         best_model_save_path=None, deterministic=True, verbose=verbose, warn=False)
        self.every = int(every)
        self.log_dir = Path(log_dir)
        self.state = state if state is not None else RunState()
        self.at_start = at_start
        self.eval_seed = int(eval_seed)
        self.curve: dict[str, list[float]] = {k: [] for k in CURVE_FIELDS}
        self._bucket = 0

    def preload(self, max_timesteps: int) -> None:
        """Keep the evaluations of an earlier process up to ``max_timesteps`` (the resumed checkpoint)."""
        path = self.log_dir / "evaluations.npz"
        if not path.is_file():
            return
        with np.load(path) as data:
            extra = {k: data[k] if k in data.files else np.full(len(data["timesteps"]), np.nan)
                     for k in CURVE_FIELDS}
            for i, (t, r, n) in enumerate(zip(data["timesteps"], data["results"], data["ep_lengths"], strict=True)):
                if int(t) <= max_timesteps:
                    self.evaluations_timesteps.append(int(t))
                    self.evaluations_results.append([float(x) for x in r])
                    self.evaluations_length.append([int(x) for x in n])
                    for k in CURVE_FIELDS:
                        self.curve[k].append(float(extra[k][i]))

    def _on_training_start(self) -> None:
        self._bucket = self.model.num_timesteps // self.every if self.every > 0 else 0
        if self.at_start and self.model.num_timesteps == 0 and not self.evaluations_timesteps:
            self.num_timesteps = 0
            self.evaluate()

    def evaluate(self) -> float:
        """Evaluate now, log, write ``evaluations.npz``; returns the mean held-out cost (= -reward)."""
        train_vn = self.model.get_vec_normalize_env()
        if train_vn is not None:
            # What sync_envs_normalization does, without needing both wrapper stacks to match (the
            # training stack may have a reward floor): the eval env is a VecNormalize(training=False).
            self.eval_env.obs_rms = copy.deepcopy(train_vn.obs_rms)
            self.eval_env.ret_rms = copy.deepcopy(train_vn.ret_rms)
        t0 = time.perf_counter()
        # The same sensor-noise draws at every evaluation and in every run of this seed: a curve is
        # reproducible, and its points differ by the policy only.
        self.eval_env.seed(self.eval_seed)
        rewards, lengths = evaluate_policy(self.model, self.eval_env, n_eval_episodes=self.n_eval_episodes,
                                           deterministic=True, return_episode_rewards=True, warn=False)
        self.state.eval_wall_s += time.perf_counter() - t0
        self.evaluations_timesteps.append(int(self.num_timesteps))
        self.evaluations_results.append([float(r) for r in rewards])
        self.evaluations_length.append([int(n) for n in lengths])
        self.curve["episodes"].append(float(self.state.episodes))
        self.curve["train_wall_s"].append(self.state.train_wall_s())
        self.curve["safety_terminations"].append(float(self.state.safety_terminations))
        self._write()
        mean = float(np.mean(rewards))
        self.last_mean_reward = mean
        self.logger.record("eval/mean_reward", mean)
        self.logger.record("eval/mean_cost", -mean)
        self.logger.record("eval/mean_ep_length", float(np.mean(lengths)))
        if self.verbose:
            print(f"held-out eval at {self.num_timesteps} steps: mean cost {-mean:.4g}")
        return -mean

    def _write(self) -> None:
        import io

        from baselines.io import atomic_write_bytes

        buf = io.BytesIO()
        np.savez(buf, timesteps=np.array(self.evaluations_timesteps), results=np.array(self.evaluations_results),
                 ep_lengths=np.array(self.evaluations_length),
                 **{k: np.array(v, dtype=float) for k, v in self.curve.items()})
        os.makedirs(self.log_dir, exist_ok=True)
        atomic_write_bytes(self.log_dir / "evaluations.npz", buf.getvalue())

    def _on_step(self) -> bool:
        if self.every > 0 and self.num_timesteps // self.every > self._bucket:
            self._bucket = self.num_timesteps // self.every
            self.evaluate()
        return True
