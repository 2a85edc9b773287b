"""The docs run and follow the code.

* Every ```python block of README.md and of the docs' Markdown pages runs unmodified from an empty
  folder (a renamed keyword breaks this test, not a user). All blocks run in one subprocess, so the
  envs' inner loops are compiled once; each block gets fresh globals and a fresh empty working
  directory, so none can lean on another's names or files.
* The env pages (docs/_ext/tt_docs.py) are written from the env classes: their keyword tables list
  exactly the code's keywords and defaults, and change when the docstring or a check changes.
* The version has one source: the changelog's newest entry and pyproject's dynamic version are
  ``tt_envs.__version__``. The README stays a front door (<= 250 lines).

`make docs` (run by `make test`) builds the whole site with warnings as errors.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import tt_envs
from tt_envs.envs.options import doc_sections, table_rows
from tt_envs.registry import ROBOTS, robot

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
sys.path.insert(0, str(DOCS / "_ext"))
import tt_docs  # noqa: E402  (the docs' extension: docs/_ext is not a package)

README_MAX_LINES = 250


def doc_files() -> list[Path]:
    """README.md and the docs' Markdown sources (not the build, not the env pages written from the code)."""
    pages = [p for p in sorted(DOCS.rglob("*.md")) if "_build" not in p.parts and p.parent != tt_docs.ENV_DIR]
    return [REPO / "README.md", *pages]


def python_blocks(path: Path) -> list[tuple[str, str]]:
    """``(FILE:LINE, code)`` of every fenced ```python block of a Markdown file."""
    blocks, lines = [], path.read_text(encoding="utf-8").splitlines()
    i = 0
    while i < len(lines):
        if lines[i].strip() == "```python":
            start = i + 1
            i = start
            while lines[i].strip() != "```":
                i += 1
            blocks.append((f"{path.relative_to(REPO)}:{start}", "\n".join(lines[start:i]) + "\n"))
        i += 1
    return blocks


BLOCKS = [b for path in doc_files() for b in python_blocks(path)]

# Runs in the subprocess: each block from a fresh empty folder with fresh globals; its output is kept.
_DRIVER = r"""
import contextlib, io, json, os, sys, tempfile, traceback
results = {}
for where, code in json.load(sys.stdin):
    out = io.StringIO()
    with tempfile.TemporaryDirectory() as folder:
        os.chdir(folder)
        try:
            with contextlib.redirect_stdout(out):
                exec(compile(code, where, "exec"), {"__name__": "__main__"})
            results[where] = {"error": None, "output": out.getvalue()}
        except BaseException:
            results[where] = {"error": traceback.format_exc(), "output": out.getvalue()}
        os.chdir(os.path.dirname(folder))
print("RESULTS " + json.dumps(results))
"""


@pytest.fixture(scope="module")
def block_results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, str | None]]:
    cwd = tmp_path_factory.mktemp("docs-code")  # empty, outside the repository: nothing to import from it
    proc = subprocess.run([sys.executable, "-c", _DRIVER], input=json.dumps(BLOCKS), cwd=cwd, text=True,
                          capture_output=True, timeout=900, env={**os.environ, "MPLBACKEND": "Agg"})
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("RESULTS ")), None)
    assert line is not None, f"the docs' code driver failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}"
    return json.loads(line[len("RESULTS "):])


def test_the_readme_and_the_guides_have_python_blocks():
    where = {w.split(":")[0] for w, _ in BLOCKS}
    assert "README.md" in where
    assert any(w.startswith("docs/guides/") for w in where), where


@pytest.mark.parametrize("where", [w for w, _ in BLOCKS])
def test_python_block_runs_from_an_empty_folder(block_results, where):
    result = block_results[where]
    assert result["error"] is None, f"{where} failed:\n{result['error']}\noutput:\n{result['output']}"


def test_readme_is_a_front_door():
    n = len((REPO / "README.md").read_text(encoding="utf-8").splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines; move detail into docs/ (at most {README_MAX_LINES})"


# ----------------------------------------------------------------------------- env pages from the code
def _page_keywords(page: str) -> dict[str, str]:
    """keyword -> default cell of an env page's ``## Arguments`` table."""
    section = page.split("\n## Arguments\n", 1)[1].split("\n## ", 1)[0]
    return {row[0].strip("`"): row[1] for row in table_rows(section)[1:]}


def _literal(cell: str):
    cell = cell.strip("`")
    if cell in ("None", "True", "False"):
        return {"None": None, "True": True, "False": False}[cell]
    return cell.strip('"') if cell.startswith('"') else float(cell)


@pytest.mark.parametrize("rob", ROBOTS, ids=[r.env_id for r in ROBOTS])
def test_env_page_lists_every_keyword_with_the_codes_default(rob):
    page = tt_docs.env_page(rob)
    keywords = rob.env_class().keywords()
    shown = _page_keywords(page)
    assert set(shown) == set(keywords), set(shown) ^ set(keywords)
    for name, default in keywords.items():
        assert _literal(shown[name]) == default, f"{rob.env_id} page: {name} shows {shown[name]}, code {default!r}"
    for heading in ("Description", "Action Space", "Observation Space", "Rewards", "Episode End",
                    "Arguments", "Scenario families", "Version History"):
        assert f"\n## {heading}\n" in page, f"{rob.env_id} page has no {heading} section"


def test_env_page_follows_a_changed_docstring_default(monkeypatch):
    puma = robot("puma")
    cls = puma.env_class()
    before = _page_keywords(tt_docs.env_page(puma))
    assert before["wall_stiffness"] == "1.0e4"
    doc = cls.__doc__.replace("| wall_stiffness | 1.0e4 |", "| wall_stiffness | 2.5e4 |")
    assert doc != cls.__doc__
    monkeypatch.setattr(cls, "__doc__", doc)
    assert _page_keywords(tt_docs.env_page(puma))["wall_stiffness"] == "2.5e4"


def test_env_page_allowed_column_is_the_codes_check(monkeypatch):
    from tt_envs.envs import options

    planar = robot("planar")
    assert "0..50" in tt_docs.allowed_values(planar.env_class())["obs_history"]
    monkeypatch.setattr(options, "MAX_OBS_HISTORY", 7)
    assert "0..7" in tt_docs.allowed_values(planar.env_class())["obs_history"]


def test_env_page_sections_are_the_docstrings():
    page = tt_docs.env_page(robot("stewart"))
    episode_end = doc_sections(robot("stewart").env_class().__doc__)["Episode End"]
    assert tt_docs.rst_to_myst(episode_end) in page


# ----------------------------------------------------------------------------- one version
def test_changelog_top_entry_is_the_package_version():
    text = (DOCS / "changelog.md").read_text(encoding="utf-8")
    top = re.search(r"^## (\S+)", text, flags=re.M)
    assert top is not None, "docs/changelog.md has no '## VERSION' entry"
    assert top.group(1) == tt_envs.__version__, f"changelog: {top.group(1)}, tt_envs.__version__: {tt_envs.__version__}"


def test_pyproject_reads_the_version_from_the_package():
    tomllib = pytest.importorskip("tomllib")
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    assert "version" not in pyproject["project"] and "version" in pyproject["project"]["dynamic"]
    assert pyproject["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "tt_envs.__version__"}


def test_the_studies_page_tables_are_the_committed_results():
    """docs/guides/studies.md's map, agents and action-space tables are what scripts/fill_studies.py makes
    from results/ (make eval rewrites them), so the page cannot drift from the results."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "scripts" / "fill_studies.py"
    spec = importlib.util.spec_from_file_location("fill_studies", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--check"]) == 0
