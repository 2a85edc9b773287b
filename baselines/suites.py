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

from tt_envs import validation as val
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
    lines: dict[str, str] | None = None

    def where(self, case: str) -> str:
        """``FILE:LINE`` of a case (for messages)."""
        return (self.lines or {}).get(case, str(self.path))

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
    """Read and check a suite file; every error names the file, the line, the entry and what is allowed."""
    config_dir = Path(config_dir)
    path = config_dir / f"{name}.yaml"
    if not path.is_file():
        raise SuiteError(f"no suite {name!r}: {path} does not exist; suites in {config_dir}: "
                         f"{available_suites(config_dir)}")
    doc = val.read_yaml_file(path, what="suite", error=SuiteError)
    at = doc.at
    data = val.check_keys(str(path), doc.data, optional=("env_id", "cases", "suite", "defaults", "pairs"),
                          error=SuiteError, what="a mapping with keys suite, env_id, cases")
    _require(str(path), data, ("env_id", "cases"))
    suite_name = data.get("suite", name)
    val.string(f"{at('suite')}: suite", suite_name, error=SuiteError)
    val.string(f"{at('env_id')}: env_id", data["env_id"], error=SuiteError)
    defaults = _or_empty(data.get("defaults"), {})
    if not isinstance(defaults, dict):
        raise SuiteError(f"{at('defaults')}: 'defaults' must be a mapping of env keywords, got {defaults!r}")
    if not isinstance(data["cases"], list) or not data["cases"]:
        raise SuiteError(f"{at('cases')}: 'cases' must be a non-empty list")
    cases = []
    allowed_case = ("case", "source", "controller", "kwargs", "description", "paper")
    lines = {}
    for i, raw in enumerate(data["cases"]):
        where = f"{at('cases', i)}: cases[{i}]"
        raw = val.check_keys(where, raw, optional=allowed_case, error=SuiteError)
        _require(where, raw, ("case", "source", "controller"))
        # A case name may be written as a number in YAML (case: 7); it is a label, kept as its text.
        if not (isinstance(raw["case"], str) and raw["case"]) and not val.is_integer(raw["case"]):
            raise SuiteError(f"{where}: case={raw['case']!r} must be a non-empty string (a case label)")
        val.string(f"{where}: source", raw["source"], choices=SOURCES, error=SuiteError)
        val.string(f"{where}: controller", raw["controller"], error=SuiteError)
        kwargs = _or_empty(raw.get("kwargs"), {})
        paper = _or_empty(raw.get("paper"), {})
        if not isinstance(kwargs, dict) or not isinstance(paper, dict):
            raise SuiteError(f"{where}: 'kwargs' and 'paper' must be mappings")
        if not isinstance(raw.get("description", ""), str):
            raise SuiteError(f"{where}: description={raw['description']!r} must be a string")
        numbers = {str(k): val.real(f"{at('cases', i, 'paper', k)}: cases[{i}].paper.{k}", v, error=SuiteError)
                   for k, v in paper.items()}
        case = Case(case=str(raw["case"]), source=raw["source"], controller=raw["controller"],
                    kwargs={**defaults, **kwargs}, description=str(raw.get("description", "")), paper=numbers)
        cases.append(case)
        lines[case.case] = at("cases", i)
    names = [c.case for c in cases]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise SuiteError(f"{path}: duplicate case name(s) {dupes}")
    pairs = []
    raw_pairs = _or_empty(data.get("pairs"), [])
    if not isinstance(raw_pairs, list):
        raise SuiteError(f"{at('pairs')}: pairs must be a list of [HC case, TT case]")
    for j, pair in enumerate(raw_pairs):
        if not (isinstance(pair, list) and len(pair) == 2 and all(str(p) in names for p in pair)):
            raise SuiteError(f"{at('pairs', j)}: pair {pair!r} must be [HC case, TT case] of cases in this suite "
                             f"{names}")
        pairs.append((str(pair[0]), str(pair[1])))
    return Suite(name=str(suite_name), env_id=str(data["env_id"]), cases=tuple(cases),
                 pairs=tuple(pairs), path=path, lines=lines)


def _or_empty(value: Any, empty: Any) -> Any:
    """An omitted or null entry is empty; a ``0``, ``""`` or ``false`` is not (it is refused as the wrong type)."""
    return empty if value is None else value


def _require(where: str, mapping: dict[str, Any], keys: tuple[str, ...]) -> None:
    for key in keys:
        if key not in mapping:
            raise SuiteError(f"{where}: missing required key {key!r}")


def probe_cases(suite: Suite, cases: tuple[Case, ...], overrides: dict[str, Any] | None = None) -> None:
    """Make each case's env once (milliseconds; nothing runs), so a bad env id, controller or keyword,
    or a paper number for a metric the env does not compute, fails before the first episode."""
    import gymnasium as gym

    import tt_envs

    if suite.env_id not in tt_envs.ENV_IDS:
        raise SuiteError(f"{suite.path}: env_id={suite.env_id!r} is not allowed; choose one of "
                         f"{sorted(tt_envs.ENV_IDS)}")
    for case in cases:
        where = f"{suite.where(case.case)}: case {case.case!r}"
        try:
            env = gym.make(suite.env_id, controller=case.controller, **{**case.kwargs, **(overrides or {})})
        except (TypeError, ValueError) as exc:
            raise SuiteError(f"{where}: the env rejects it: {exc}") from None
        try:
            metrics = env.unwrapped.episode_metrics()
        finally:
            env.close()
        unknown = sorted(set(case.paper) - set(metrics))
        if unknown:
            raise SuiteError(f"{where}: paper numbers for unknown metric(s) {unknown}; metrics: {sorted(metrics)}")
