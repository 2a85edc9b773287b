"""Checks at the door, shared by every reader of user input (scenarios, YAML files, CLI arguments).

Why a small module of our own and not a validation library (pydantic v2 was considered): every
message must name the file *and line* of a YAML key, which a model validator does not know; the
checks that matter are physical ranges with their reason and consistency with the env a file is
used with (force limit, physics step, workspace), i.e. custom validators in any library; and the
scenario table, the gains and the suites are keyed by names that depend on the robot, not fixed
fields. What remains generic (a real number is an ``int`` or ``float`` and not a ``bool`` or a
string, finiteness, a range, an integer) is a handful of functions here, and a YAML loader that
records the line of every mapping key and list item.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

ErrorType = Callable[[str], Exception]


# ----------------------------------------------------------------------------- numbers
def is_real(value: Any) -> bool:
    """An ``int`` or ``float`` (numpy's too), not a ``bool`` (``True`` is an int to Python) nor a string."""
    if isinstance(value, bool) or type(value).__name__ == "bool_":
        return False
    return isinstance(value, numbers.Real)


def is_integer(value: Any) -> bool:
    """The one integer rule of every keyword, config value and CLI number: an ``int`` or a NumPy integer
    (``np.int64(5)``, what arithmetic on arrays hands back), never a ``bool`` (``True`` is an int to
    Python) nor ``np.bool_``, never a float (``5.0`` neither: a count is written as one)."""
    if isinstance(value, bool) or type(value).__name__ == "bool_":
        return False
    return isinstance(value, numbers.Integral)


def describe_range(lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False, hi_open: bool = False,
                   unit: str = "") -> str:
    """``"> 0 and <= 1.5 N"``: the allowed interval in words (finite is always required)."""
    u = f" {unit}" if unit and unit != "-" else ""
    parts = []
    if lo > -math.inf:
        parts.append(f"{'>' if lo_open else '>='} {lo:g}{u}")
    if hi < math.inf:
        parts.append(f"{'<' if hi_open else '<='} {hi:g}{u}")
    return "finite" + ("" if not parts else ", " + " and ".join(parts))


def real(where: str, value: Any, *, lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False,
         hi_open: bool = False, unit: str = "", reason: str = "", error: ErrorType = ValueError) -> float:
    """``value`` as a float if it is a finite real number in the interval; otherwise raise ``error``
    with ``where=value``, what is allowed and, for a range violation, ``reason``."""
    if not is_real(value):
        raise error(f"{where}={value!r} is not allowed: must be a real number (int or float), got "
                    f"{type(value).__name__}")
    v = float(value)
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        why = f" ({reason})" if reason and math.isfinite(v) else ""
        raise error(f"{where}={value!r} is not allowed: must be "
                    f"{describe_range(lo, hi, lo_open=lo_open, hi_open=hi_open, unit=unit)}{why}")
    return v


def integer(where: str, value: Any, *, lo: int | None = None, hi: int | None = None, reason: str = "",
            error: ErrorType = ValueError) -> int:
    """``value`` as an int if it is an integer in ``[lo, hi]``; otherwise raise naming it."""
    if not is_integer(value):
        raise error(f"{where}={value!r} is not allowed: must be an integer (int or NumPy integer, not a bool or a "
                    f"float), got {type(value).__name__}")
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        rng = " and ".join(p for p in ((f">= {lo}" if lo is not None else ""), (f"<= {hi}" if hi is not None else ""))
                           if p)
        raise error(f"{where}={value!r} is not allowed: must be an integer {rng}" + (f" ({reason})" if reason else ""))
    return v


def string(where: str, value: Any, *, choices: Sequence[str] | None = None, error: ErrorType = ValueError) -> str:
    """A non-empty string (one of ``choices`` if given); otherwise raise naming it."""
    if not isinstance(value, str) or not value:
        raise error(f"{where}={value!r} is not allowed: must be a non-empty string, got {type(value).__name__}")
    if choices is not None and value not in choices:
        raise error(f"{where}={value!r} is not allowed; choose one of {list(choices)}")
    return value


def one_line(message: Any) -> str:
    """A message on one line (CLI errors are one line: exceptions from libraries may span several)."""
    return " ".join(str(message).split())


# ----------------------------------------------------------------------------- YAML with line numbers
class NumberLoader(yaml.SafeLoader):
    """SafeLoader that also reads ``1e-4`` (no dot) as a float, as a reader of the file expects.

    PyYAML follows YAML 1.1, where ``1e-4`` is a string: a learning rate or a stiffness written that
    way would otherwise arrive as ``"1e-4"`` (and be refused as not a number).
    """


NumberLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+][0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."),
)


@dataclass
class YamlDoc:
    """A parsed YAML file and the line (1-based) of every mapping key and list item, by key path.

    ``doc.at("scenarios", 3, "stiffness")`` is ``"FILE:LINE"`` of that key (or of the nearest enclosing
    entry the path reaches), for messages.
    """

    data: Any
    path: Path | str
    lines: dict[tuple[Hashable, ...], int] = field(default_factory=dict)

    def line(self, *keys: Hashable) -> int | None:
        keys = tuple(keys)
        while keys:
            if keys in self.lines:
                return self.lines[keys]
            keys = keys[:-1]
        return self.lines.get((), None)

    def at(self, *keys: Hashable) -> str:
        n = self.line(*keys)
        return f"{self.path}:{n}" if n is not None else str(self.path)


def _record_lines(node: yaml.Node, prefix: tuple[Hashable, ...], out: dict[tuple[Hashable, ...], int],
                  loader: yaml.SafeLoader) -> None:
    out.setdefault(prefix, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            try:
                key = loader.construct_object(k, deep=True) if isinstance(k, yaml.ScalarNode) else k.start_mark.line
            except yaml.YAMLError:
                continue
            if not isinstance(key, Hashable):
                continue
            path = (*prefix, key)
            out[path] = k.start_mark.line + 1
            _record_lines(v, path, out, loader)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            out[(*prefix, i)] = item.start_mark.line + 1
            _record_lines(item, (*prefix, i), out, loader)


def parse_yaml(text: str, path: Path | str = "<string>", *, error: ErrorType = ValueError,
               loader: type[yaml.SafeLoader] = NumberLoader) -> YamlDoc:
    """Parse ``text``; a syntax error is raised as ``error`` naming ``path:line`` and the problem."""
    ld = None
    try:
        ld = loader(text)  # the reader already refuses control characters (a NUL byte) here
        node = ld.get_single_node()
        data = None if node is None else ld.construct_document(node)
        lines: dict[tuple[Hashable, ...], int] = {}
        if node is not None:
            _record_lines(node, (), lines, ld)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        if mark is None and isinstance(exc, yaml.reader.ReaderError):  # a character the reader refuses
            where = f"{path}:{text.count(chr(10), 0, exc.position) + 1}"
            ch = chr(exc.character) if isinstance(exc.character, int) else exc.character
            problem = f"character {ch!r} is not allowed in YAML ({exc.reason})"
        else:
            where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
            problem = getattr(exc, "problem", None) or str(exc)
        raise error(f"{where}: not valid YAML: {one_line(problem)}") from None
    finally:
        if ld is not None:
            ld.dispose()
    return YamlDoc(data=data, path=path, lines=lines)


def read_yaml_file(path: str | Path, *, what: str = "file", error: ErrorType = ValueError,
                   loader: type[yaml.SafeLoader] = NumberLoader) -> YamlDoc:
    """Read and parse a YAML file; a missing, unreadable, non-UTF-8 or invalid one raises ``error``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except IsADirectoryError:
        raise error(f"{what} {str(p)!r} is a directory, not a YAML file") from None
    except FileNotFoundError:
        raise error(f"{what} {str(p)!r} does not exist") from None
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not a text (UTF-8) YAML file: {exc.reason} at byte {exc.start}") from None
    except OSError as exc:
        raise error(f"cannot read {what} {str(p)!r}: {exc.strerror or exc}") from None
    return parse_yaml(text, p, error=error, loader=loader)


def check_keys(where: str, mapping: Any, *, required: Sequence[str] = (), optional: Sequence[str] = (),
               error: ErrorType = ValueError, what: str = "a mapping") -> dict[str, Any]:
    """``mapping`` as a dict with string keys, all of them known and the required ones present."""
    if not isinstance(mapping, dict):
        raise error(f"{where}: expected {what}, got {type(mapping).__name__} {mapping!r:.80}")
    bad = [k for k in mapping if not isinstance(k, str)]
    if bad:
        raise error(f"{where}: keys must be strings, got {bad!r}")
    allowed = (*required, *optional)
    unknown = sorted(set(mapping) - set(allowed))
    if unknown:
        raise error(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    missing = [k for k in required if k not in mapping]
    if missing:
        raise error(f"{where}: missing key(s) {missing} (required: {list(required)})")
    return dict(mapping)
