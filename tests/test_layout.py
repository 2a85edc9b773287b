"""The import graph of the four packages, read from the source with ``ast`` (module-level and
function-level imports alike, so a lazy import cannot hide an arrow): no module imports itself back
through others, and the packages stack ``tt_envs`` < ``baselines`` < ``agents`` < ``studies``, each
importing only its own level and the ones below (docs/design.md, *Package layout and dependencies*)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: Bottom first: a package may import its own modules and those of the packages before it.
LAYERS = ("tt_envs", "baselines", "agents", "studies")
#: Arrows up that design.md names, with why. ``tt-eval --gains/--policy`` (a baselines CLI) reads the
#: gains file and the trained-policy bundle with the readers that sit beside their writers in agents,
#: only when those options are given.
UPWARD_ALLOWED = {
    ("baselines.heldout", "agents.gains"),
    ("baselines.heldout", "agents.policy"),
}


def modules() -> dict[str, Path]:
    out = {}
    for top in LAYERS:
        for p in sorted((REPO / top).rglob("*.py")):
            if "__pycache__" in p.parts:
                continue
            parts = list(p.relative_to(REPO).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = p
    return out


MODULES = modules()


def _known(name: str) -> str | None:
    """The deepest module of ours that ``name`` (a dotted import path) names or lies in."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in MODULES:
            return candidate
    return None


def imports_of(module: str) -> set[str]:
    """Our modules that ``module`` imports anywhere in its source. ``from pkg import sub`` is an arrow
    to ``pkg.sub`` alone when ``sub`` is a module (``pkg``'s own ``__init__`` only counts when names come
    from it): a submodule that imports a sibling through its package is not a circle with that package."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                root = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                base = ".".join([*root, *([base] if base else [])])
            subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in MODULES]
            targets = subs if len(subs) == len(node.names) else [*subs, base]
        else:
            continue
        for t in targets:
            k = _known(t)
            if k is not None and k != module:
                out.add(k)
    return out


GRAPH = {m: imports_of(m) for m in MODULES}


def test_the_packages_are_found():
    assert {m.split(".")[0] for m in MODULES} == set(LAYERS)
    assert "studies.headroom.cli" in MODULES and "agents.config" in MODULES


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    cycles = _cycles(GRAPH)
    assert not cycles, "modules that import each other (directly or through others): " + "; ".join(
        " <-> ".join(c) for c in cycles)


def test_the_layering_points_down():
    rank = {top: i for i, top in enumerate(LAYERS)}
    up = sorted((a, b) for a, targets in GRAPH.items() for b in targets
                if rank[b.split(".")[0]] > rank[a.split(".")[0]] and (a, b) not in UPWARD_ALLOWED)
    assert not up, f"imports up the layering {' < '.join(LAYERS)}: {up}"


def test_the_allowed_upward_arrows_still_exist():
    """An exception that the code no longer needs is dropped from the list (and from design.md)."""
    assert all(b in GRAPH[a] for a, b in UPWARD_ALLOWED)


@pytest.mark.parametrize("source, expected", [
    ("from tt_envs import families, scenarios\n", {"tt_envs.families", "tt_envs.scenarios"}),
    ("def f():\n    from agents.config import ConfigError\n", {"agents.config"}),
    ("import tt_envs.envs.base\n", {"tt_envs.envs.base"}),
    ("from tt_envs import ENV_IDS, scenarios\n", {"tt_envs", "tt_envs.scenarios"}),
])
def test_the_reader_sees_every_kind_of_import(tmp_path, monkeypatch, source, expected):
    path = tmp_path / "probe.py"
    path.write_text(source)
    monkeypatch.setitem(MODULES, "studies.probe", path)
    assert imports_of("studies.probe") == expected


def test_no_private_name_is_imported_across_packages():
    """A package reaches another only through its public names: ``from agents.tune import _x`` in studies
    would tie the studies to a detail agents may change (issue 32: public seams). Within a package a
    private helper is shared freely."""
    bad = []
    for module, path in MODULES.items():
        top = module.split(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, ast.ImportFrom) or node.level or not node.module:
                continue
            source = node.module.split(".")[0]
            if source in LAYERS and source != top:
                bad += [f"{module}: from {node.module} import {a.name}" for a in node.names
                        if a.name.startswith("_") and not a.name.startswith("__")]
    assert not bad, bad


#: Private attributes of objects that are not ours, read outside tt_envs, with why: the namedtuple API
#: (public by its own convention) and Optuna's trial id and storage, which its public API does not give a
#: running trial's heartbeat (agents/storage.py).
FOREIGN_PRIVATE = {"_replace", "_asdict", "_fields", "_trial_id", "_storage"}


def private_reads(path: Path) -> list[str]:
    """``obj._name`` reads in ``path`` whose object is not ``self`` or ``cls`` (the class's own state)."""
    bad = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if not isinstance(node, ast.Attribute):
            continue
        name = node.attr
        if not name.startswith("_") or name.startswith("__") or name in FOREIGN_PRIVATE:
            continue
        if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
            continue
        bad.append(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
    return bad


def test_no_private_attribute_is_read_across_packages():
    """The benchmarks, the agents' vector adapter and the studies drive the envs through public
    methods (``control_inputs``, ``leg_readings``, ``reset_env``, ``step_envs``, ``step_info``), so the
    envs' buffers can change without breaking them (issue 32)."""
    bad = [hit for module, path in MODULES.items() if module.split(".")[0] != "tt_envs"
           for hit in private_reads(path)]
    assert not bad, bad


def test_the_private_read_check_sees_reads(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("def f(env):\n    a = env._J\n    b = env.unwrapped._x[0]\n    env._sense()\n"
                     "class C:\n    def g(self):\n        return self._y, cls_like._replace()\n")
    assert private_reads(probe) == ["probe.py:2: env._J", "probe.py:3: env.unwrapped._x", "probe.py:4: env._sense"]
