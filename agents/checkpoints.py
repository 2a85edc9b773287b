"""Atomic saves of models, VecNormalize statistics and checkpoints, and finding the latest checkpoint.

Every file is written to a temporary name in its own folder and moved into place with ``os.replace``
(``baselines.io``), so a run killed mid-save leaves either the old file or the new one, never a
truncated zip that ``--resume`` or ``load_trained_policy`` would choke on. A checkpoint is complete
only once its ``state_N_steps.json`` exists: it is written last.
"""

from __future__ import annotations

import io
import json
import pickle
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from baselines.io import atomic_write_bytes, atomic_write_json

_MODEL_RE = re.compile(r"^model_(\d+)_steps\.zip$")


def save_model(model: Any, path: str | Path) -> None:
    """``model.save`` into memory, then one atomic write."""
    buf = io.BytesIO()
    model.save(buf)
    atomic_write_bytes(path, buf.getvalue())


def save_vecnormalize(vec_normalize: Any, path: str | Path) -> None:
    """The same bytes ``VecNormalize.save`` writes (a pickle without the wrapped env), atomically."""
    atomic_write_bytes(path, pickle.dumps(vec_normalize))


def save_replay_buffer(model: Any, path: str | Path) -> None:
    buf = io.BytesIO()
    model.save_replay_buffer(buf)
    atomic_write_bytes(path, buf.getvalue())


@dataclass(frozen=True)
class Checkpoint:
    steps: int
    model: Path
    vecnormalize: Path | None
    replay_buffer: Path | None
    state: dict[str, Any]


def checkpoint_paths(ckpt_dir: Path, steps: int) -> dict[str, Path]:
    return {
        "model": ckpt_dir / f"model_{steps}_steps.zip",
        "vecnormalize": ckpt_dir / f"vecnormalize_{steps}_steps.pkl",
        "replay_buffer": ckpt_dir / f"replay_buffer_{steps}_steps.pkl",
        "state": ckpt_dir / f"state_{steps}_steps.json",
    }


def save_checkpoint(ckpt_dir: str | Path, model: Any, vec_normalize: Any | None, state: dict[str, Any],
                    *, replay_buffer: bool = False) -> Path:
    """Model, VecNormalize (if any), replay buffer (off-policy; only the newest is kept: they are
    large), then the state JSON that marks the checkpoint complete. Returns the model's path."""
    ckpt_dir = Path(ckpt_dir)
    steps = int(model.num_timesteps)
    paths = checkpoint_paths(ckpt_dir, steps)
    if vec_normalize is not None:
        save_vecnormalize(vec_normalize, paths["vecnormalize"])
    if replay_buffer:
        save_replay_buffer(model, paths["replay_buffer"])
    save_model(model, paths["model"])
    atomic_write_json(paths["state"], {**state, "num_timesteps": steps})
    if replay_buffer:
        for old in ckpt_dir.glob("replay_buffer_*_steps.pkl"):
            if old != paths["replay_buffer"]:
                old.unlink(missing_ok=True)
    return paths["model"]


def latest_checkpoint(ckpt_dir: str | Path) -> Checkpoint | None:
    """The complete checkpoint with the most timesteps in ``ckpt_dir`` (None if there is none)."""
    ckpt_dir = Path(ckpt_dir)
    if not ckpt_dir.is_dir():
        return None
    found = []
    for p in ckpt_dir.iterdir():
        m = _MODEL_RE.match(p.name)
        if m:
            found.append(int(m.group(1)))
    for steps in sorted(found, reverse=True):
        paths = checkpoint_paths(ckpt_dir, steps)
        if not paths["state"].is_file():
            continue  # interrupted before it was complete
        try:
            state = json.loads(paths["state"].read_text())
        except (OSError, ValueError):
            continue
        return Checkpoint(
            steps=steps, model=paths["model"],
            vecnormalize=paths["vecnormalize"] if paths["vecnormalize"].is_file() else None,
            replay_buffer=paths["replay_buffer"] if paths["replay_buffer"].is_file() else None,
            state=state,
        )
    return None
