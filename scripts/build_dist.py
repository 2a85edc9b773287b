"""Build the sdist and, from it, the wheel, as a release would, without touching the repository.

    python scripts/build_dist.py --out DIR                  # DIR/tt_envs-*.tar.gz, DIR/tt_envs-*.whl
    python scripts/build_dist.py --out DIR --no-isolation   # build with this interpreter's setuptools

The repository's files (``git ls-files``: tracked and untracked-but-not-ignored, i.e. what a clean
clone plus your uncommitted work holds) are copied to a temporary folder first, because setuptools
writes ``*.egg-info`` and ``build/`` into the folder it builds from, and a stale ``build/lib`` can put
deleted files into a wheel. The wheel is built from the unpacked sdist, so a file the sdist misses is
missing from the wheel too. Used by ``make wheel-check`` (scripts/check_wheel.sh) and
tests/test_packaging.py.
"""

from __future__ import annotations

import argparse
import ast
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: Folders never copied when the repository is not a git work tree.
_SKIP = {".git", ".venv", "build", "dist", "runs", "bench", "__pycache__", ".pytest_cache", ".ruff_cache"}


def source_files(repo: Path = REPO) -> list[Path]:
    """The files a build may see, relative to ``repo``."""
    try:
        out = subprocess.run(["git", "-C", str(repo), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                             check=True, capture_output=True).stdout.decode()
        names = [Path(n) for n in out.split("\0") if n]
    except (OSError, subprocess.CalledProcessError):
        names = [p.relative_to(repo) for p in repo.rglob("*")
                 if p.is_file() and not _SKIP.intersection(p.relative_to(repo).parts) and ".egg-info" not in str(p)]
    return [n for n in names if (repo / n).is_file()]  # tracked files deleted in the work tree are skipped


def build_requirements(repo: Path = REPO) -> list[str]:
    """``[build-system] requires`` of pyproject.toml."""
    text = (repo / "pyproject.toml").read_text()
    try:
        import tomllib  # Python 3.11+
    except ImportError:  # 3.10: the one line we need
        match = re.search(r"^\[build-system\][^\[]*?^requires\s*=\s*(\[.*?\])", text, re.M | re.S)
        return list(ast.literal_eval(match.group(1))) if match else []
    return list(tomllib.loads(text).get("build-system", {}).get("requires", []))


def _can_build(python: str) -> bool:
    """Whether ``python`` has a setuptools that builds this project without the ``wheel`` package (70.1+)."""
    code = ("import re, setuptools; v = tuple(int(x) for x in re.findall(r'\\d+', setuptools.__version__)[:2]); "
            "raise SystemExit(v < (70, 1))")
    return subprocess.run([python, "-c", code], capture_output=True).returncode == 0


def _builder(python: str, tmp: Path) -> str:
    """An interpreter with the build requirements: ``python`` if it has them (a dev venv), else a
    throw-away venv with them installed (as ``python -m build`` would make; Python 3.12+ venvs have
    no setuptools)."""
    if _can_build(python):
        return python
    env = tmp / "build-env"
    subprocess.run([python, "-m", "venv", str(env)], check=True, capture_output=True)
    exe = str(env / ("Scripts" if sys.platform == "win32" else "bin") / "python")
    subprocess.run([exe, "-m", "pip", "install", "--quiet", *build_requirements()], check=True, capture_output=True)
    return exe


def build(out: Path, *, isolation: bool = True, python: str = sys.executable) -> tuple[Path, Path]:
    """(sdist, wheel) written into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="tt-build-") as tmp:
        python = _builder(python, Path(tmp))
        src = Path(tmp) / "src"
        for name in source_files():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, src / name)
        # setuptools' PEP 517 hook directly: no extra package, no network; the sdist needs no isolation
        # to be right (it only lists files), the wheel gets it unless --no-isolation.
        code = "import sys; from setuptools import build_meta; print(build_meta.build_sdist(sys.argv[1]))"
        name = subprocess.run([python, "-c", code, str(out)], cwd=src, check=True, capture_output=True,
                              text=True).stdout.strip().splitlines()[-1]
        sdist = out / name
        with tarfile.open(sdist) as tar:
            # The "data" filter (refuse links and paths out of the folder) where Python has it (3.10.12+).
            kw = {"filter": "data"} if hasattr(tarfile, "data_filter") else {}
            tar.extractall(Path(tmp) / "sdist", **kw)
        (unpacked,) = (Path(tmp) / "sdist").iterdir()
        cmd = [python, "-m", "pip", "wheel", "--no-deps", "--quiet", "--wheel-dir", str(out), str(unpacked)]
        if not isolation:
            cmd.insert(4, "--no-build-isolation")
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode:
            raise RuntimeError(f"building the wheel failed ({' '.join(cmd)}):\n{res.stdout}\n{res.stderr}")
    wheels = sorted(out.glob("tt_envs-*.whl"), key=lambda p: p.stat().st_mtime)
    if not wheels:
        raise RuntimeError(f"pip wheel wrote no tt_envs wheel into {out}")
    return sdist, wheels[-1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for the sdist and the wheel")
    ap.add_argument("--no-isolation", action="store_true",
                    help="build the wheel with this interpreter's setuptools (faster, offline)")
    args = ap.parse_args(argv)
    sdist, wheel = build(args.out, isolation=not args.no_isolation)
    print(sdist)
    print(wheel)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
