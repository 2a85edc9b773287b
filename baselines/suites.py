"""Evaluation suites: YAML files under ``configs/`` naming the paper's cases.

A suite file has ``suite``, ``env_id``, optional ``defaults`` (env keywords for every case),
optional ``pairs`` (HC/TT case pairs to compare) and ``cases``: each with ``case``, ``source``
(``paper`` / ``reconstructed`` / ``defined``), ``controller``, ``kwargs``, ``description`` and
``paper``: the paper's numbers keyed by our metric names (:func:`tt_envs.metrics.error_summary`),
e.g. ``{force_sum: 2409, position_sum: 124.7}`` or per axis ``{position_sum_z: 8.4, force_sum_x: 2.4e3}``.
The report compares every metric that any case of the suite has a paper number for.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from tt_envs.resources import config_dir

#: The shipped configs (the repository's configs/, installed as package data); ``tt-eval --config-dir``
#: overrides it.
DEFAULT_CONFIG_DIR = config_dir()
SOURCES = ("paper", "reconstructed", "defined")


class SuiteError(ValueError):
    """A malformed suite file; the message names the file, the entry and what is allowed."""


@dataclass(frozen=True)
class Case:
    case: str
    source: str
    controller: str
    kwargs: dict[str, Any]
    description: str
    paper: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Suite:
    name: str
    env_id: str
    cases: tuple[Case, ...]
    pairs: tuple[tuple[str, str], ...]
    path: Path

    def select(self, names: list[str] | None) -> tuple[Case, ...]:
        if not names:
            return self.cases
        known = {c.case: c for c in self.cases}
        bad = [n for n in names if n not in known]
        if bad:
            raise SuiteError(f"unknown case(s) {bad} in suite {self.name!r}; cases: {list(known)}")
        return tuple(known[n] for n in names)


def available_suites(config_dir: Path = DEFAULT_CONFIG_DIR) -> list[str]:
    return sorted(p.stem for p in Path(config_dir).glob("*.yaml") if _is_suite(p))


def _is_suite(path: Path) -> bool:
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError):
        return False
    return isinstance(data, dict) and "cases" in data and "env_id" in data


def load_suite(name: str, config_dir: Path = DEFAULT_CONFIG_DIR) -> Suite:
    config_dir = Path(config_dir)
    path = config_dir / f"{name}.yaml"
    if not path.is_file():
        raise SuiteError(f"no suite {name!r}: {path} does not exist; suites in {config_dir}: "
                         f"{available_suites(config_dir)}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise SuiteError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise SuiteError(f"{path}: expected a mapping with keys suite, env_id, cases")
    allowed_top = {"suite", "env_id", "defaults", "pairs", "cases"}
    extra = set(data) - allowed_top
    if extra:
        raise SuiteError(f"{path}: unknown key(s) {sorted(extra)}; allowed: {sorted(allowed_top)}")
    for key in ("env_id", "cases"):
        if key not in data:
            raise SuiteError(f"{path}: missing required key {key!r}")
    defaults = data.get("defaults") or {}
    if not isinstance(defaults, dict):
        raise SuiteError(f"{path}: 'defaults' must be a mapping of env keywords, got {defaults!r}")
    if not isinstance(data["cases"], list) or not data["cases"]:
        raise SuiteError(f"{path}: 'cases' must be a non-empty list")
    cases = []
    allowed_case = {"case", "source", "controller", "kwargs", "description", "paper"}
    for i, raw in enumerate(data["cases"]):
        where = f"{path}: cases[{i}]"
        if not isinstance(raw, dict):
            raise SuiteError(f"{where}: expected a mapping, got {raw!r}")
        extra = set(raw) - allowed_case
        if extra:
            raise SuiteError(f"{where}: unknown key(s) {sorted(extra)}; allowed: {sorted(allowed_case)}")
        for key in ("case", "source", "controller"):
            if key not in raw:
                raise SuiteError(f"{where}: missing required key {key!r}")
        if raw["source"] not in SOURCES:
            raise SuiteError(f"{where}: source={raw['source']!r}; allowed: {list(SOURCES)}")
        kwargs = raw.get("kwargs") or {}
        paper = raw.get("paper") or {}
        if not isinstance(kwargs, dict) or not isinstance(paper, dict):
            raise SuiteError(f"{where}: 'kwargs' and 'paper' must be mappings")
        cases.append(Case(case=str(raw["case"]), source=raw["source"], controller=str(raw["controller"]),
                          kwargs={**defaults, **kwargs}, description=str(raw.get("description", "")),
                          paper={k: float(v) for k, v in paper.items()}))
    names = [c.case for c in cases]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise SuiteError(f"{path}: duplicate case name(s) {dupes}")
    pairs = []
    for pair in data.get("pairs") or []:
        if not (isinstance(pair, list) and len(pair) == 2 and all(str(p) in names for p in pair)):
            raise SuiteError(f"{path}: pair {pair!r} must be [HC case, TT case] of cases in this suite")
        pairs.append((str(pair[0]), str(pair[1])))
    return Suite(name=str(data.get("suite", name)), env_id=str(data["env_id"]), cases=tuple(cases),
                 pairs=tuple(pairs), path=path)
