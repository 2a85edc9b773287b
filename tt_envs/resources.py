"""The YAML files the package ships: paper suites, held-out sets and training configs.

They live in the repository's top-level ``configs/`` (the layout the README shows) and are installed
as the package ``tt_envs.configs`` (``package-dir`` in pyproject.toml), so a wheel, a plain
``pip install .`` and an editable install all read them here, through :mod:`importlib.resources`;
nothing in the package looks for them relative to the source tree. Names are relative to
``configs/``, with ``/`` as separator::

    config_path("heldout/puma.yaml")     # Path of the shipped file
    open_config("puma.yaml").read()      # its text
    config_files()                       # ["heldout/planar-force_bursts.yaml", ..., "train/stewart_gains.yaml"]
    user_path("configs/train/puma_gains.yaml")   # a path a user typed (see there)
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path, PurePosixPath
from typing import TextIO

#: The package the repository's configs/ is installed as.
PACKAGE = "tt_envs.configs"
#: How a user-typed path names the shipped files (the repository's folder name).
REPO_FOLDER = "configs"


class ConfigNotFoundError(FileNotFoundError):
    """A shipped config that does not exist; the message names it and the folder searched."""


def config_dir() -> Path:
    """The folder holding the shipped configs (the repository's configs/ in an editable install)."""
    root = resources.files(PACKAGE)
    # A real folder whenever the package is installed by pip; a zip import would not be one, and
    # the package does not support it anyway (numba's cache=True kernels need a writable folder).
    if not isinstance(root, Path) or not root.is_dir():
        raise ConfigNotFoundError(f"the shipped configs ({PACKAGE}) are not a folder on disk: {root!r}; "
                                  "install tt-envs with pip (wheel, sdist or editable), not as a zip")
    return root


def _relative(name: str | PurePosixPath) -> PurePosixPath:
    rel = PurePosixPath(name)
    if rel.is_absolute() or ".." in rel.parts or not rel.parts:
        raise ValueError(f"config name {str(name)!r} must be a relative path inside {REPO_FOLDER}/, "
                         "e.g. 'heldout/puma.yaml'")
    return rel


def config_path(name: str | PurePosixPath) -> Path:
    """Path of the shipped file ``name`` (e.g. ``"heldout/puma.yaml"``); raises
    :class:`ConfigNotFoundError` naming the file, the folder searched and what it holds."""
    root = config_dir()
    path = root.joinpath(*_relative(name).parts)
    if not path.is_file():
        raise ConfigNotFoundError(f"no shipped config {str(name)!r}: {path} does not exist "
                                  f"(package {PACKAGE} in {root}); shipped: {config_files()}")
    return path


def open_config(name: str | PurePosixPath) -> TextIO:
    """The shipped file ``name`` opened for reading as UTF-8 text."""
    return config_path(name).open(encoding="utf-8")


def config_files() -> list[str]:
    """Every shipped config file, relative to ``configs/`` (``"heldout/puma.yaml"``), sorted."""
    root = config_dir()
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*")
                  if p.is_file() and p.name != "__init__.py" and "__pycache__" not in p.parts)


def user_path(path: str | Path) -> Path:
    """A config path a user gave (``--config``): the file itself if it exists (a relative path is
    relative to the working directory, as always); otherwise, if it is a relative path under
    ``configs/`` (``configs/train/puma_gains.yaml``, as the README writes it), the shipped file of
    that name, so the README's commands work outside the repository too. Anything else is returned
    unchanged, for the caller's reader to report as missing."""
    p = Path(path)
    if p.exists() or p.is_absolute() or len(p.parts) < 2 or p.parts[0] != REPO_FOLDER:
        return p
    try:
        return config_path(PurePosixPath(*p.parts[1:]))
    except (ConfigNotFoundError, ValueError):
        return p
