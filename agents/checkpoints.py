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


def model_zip_problem(path: Path) -> str | None:
    """Why ``path`` is not an intact SB3 model zip (``None`` if it is): missing, empty, truncated or damaged."""
    import zipfile

    try:
        if path.stat().st_size == 0:
            return f"{path.name} is empty"
        if not zipfile.is_zipfile(path):
            return f"{path.name} is not a zip file (truncated?)"
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()  # CRC of every member: catches a truncated or damaged archive
            if bad is not None:
                return f"{path.name}: member {bad!r} is damaged"
            if "data" not in zf.namelist() or "policy.pth" not in zf.namelist():
                return f"{path.name} is not an SB3 model (no data or policy.pth)"
            json.loads(zf.read("data"))
    except FileNotFoundError:
        return f"{path.name} is missing"
    except Exception as exc:  # BadZipFile, zlib.error, EOFError, OSError: whatever a damaged archive raises
        return f"{path.name} cannot be read ({type(exc).__name__}: {exc})"
    return None


def model_space_shapes(path: Path) -> dict[str, tuple[int, ...] | None]:
    """``observation_space`` and ``action_space`` shapes recorded in an SB3 model zip (without loading torch)."""
    import zipfile

    with zipfile.ZipFile(path) as zf:
        data = json.loads(zf.read("data"))
    out: dict[str, tuple[int, ...] | None] = {}
    for key in ("observation_space", "action_space"):
        entry = data.get(key)
        shape = entry.get("_shape") if isinstance(entry, dict) else None
        out[key] = tuple(int(n) for n in shape) if isinstance(shape, list) else None
    return out


def load_vecnormalize(path: Path) -> Any:
    """The pickled VecNormalize statistics; raises ``ValueError`` naming the file if empty, truncated or foreign."""
    try:
        with open(path, "rb") as fh:
            obj = pickle.load(fh)  # noqa: S301 - our own run's file
    except FileNotFoundError:
        raise ValueError(f"{path} is missing") from None
    except (OSError, EOFError, pickle.UnpicklingError, AttributeError, ImportError, IndexError, TypeError,
            ValueError) as exc:
        raise ValueError(f"{path} is not a readable VecNormalize pickle (empty or truncated?): "
                         f"{type(exc).__name__}: {exc}") from None
    if not hasattr(obj, "obs_rms") or not hasattr(obj, "normalize_obs"):
        raise ValueError(f"{path} holds a {type(obj).__name__}, not VecNormalize statistics")
    return obj


def vecnormalize_obs_shape(vn: Any) -> tuple[int, ...] | None:
    rms = getattr(vn, "obs_rms", None)
    mean = getattr(rms, "mean", None)
    return tuple(mean.shape) if mean is not None and hasattr(mean, "shape") else None


def checkpoint_problem(paths: dict[str, Path], *, need_vecnormalize: bool = False) -> str | None:
    """Why a checkpoint cannot be resumed from (``None`` if it can)."""
    problem = model_zip_problem(paths["model"])
    if problem:
        return problem
    if paths["vecnormalize"].is_file():
        try:
            load_vecnormalize(paths["vecnormalize"])
        except ValueError as exc:
            return str(exc)
    elif need_vecnormalize:
        return f"{paths['vecnormalize'].name} is missing (the run normalises observations)"
    if paths["replay_buffer"].is_file() and paths["replay_buffer"].stat().st_size == 0:
        return f"{paths['replay_buffer'].name} is empty"
    return None


def latest_checkpoint(ckpt_dir: str | Path, *, verify: bool = False, need_vecnormalize: bool = False,
                      skipped: list[tuple[int, str]] | None = None) -> Checkpoint | None:
    """The complete checkpoint with the most timesteps in ``ckpt_dir`` (None if there is none).

    With ``verify``, a checkpoint whose model zip is truncated or damaged, or whose VecNormalize pickle
    is empty, truncated or (with ``need_vecnormalize``) missing, is passed over for the previous one;
    ``skipped`` collects ``(timesteps, reason)`` of each one passed over.
    """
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
            if skipped is not None:
                skipped.append((steps, f"{paths['state'].name} is missing (interrupted before it was complete)"))
            continue  # interrupted before it was complete
        try:
            state = json.loads(paths["state"].read_text())
            if not isinstance(state, dict):
                raise ValueError("not a mapping")
        except (OSError, ValueError) as exc:
            if skipped is not None:
                skipped.append((steps, f"{paths['state'].name} is not readable JSON ({exc})"))
            continue
        if verify:
            problem = checkpoint_problem(paths, need_vecnormalize=need_vecnormalize)
            if problem:
                if skipped is not None:
                    skipped.append((steps, problem))
                continue
        return Checkpoint(
            steps=steps, model=paths["model"],
            vecnormalize=paths["vecnormalize"] if paths["vecnormalize"].is_file() else None,
            replay_buffer=paths["replay_buffer"] if paths["replay_buffer"].is_file() else None,
            state=state,
        )
    return None
