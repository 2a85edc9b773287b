"""The law catalogue: every control law is one file of this package (its kernel, its :class:`Law`
subclass and its docs text), found by :func:`catalogue`.

A robot offers a law by giving it nominal gains (its ``law_gains`` entry, :class:`~tt_envs.control.
table.LawGains`); its controller table, the ``controller`` keyword's check and the docstrings' controller
row and Action Space text are derived from the catalogue and those entries
(:func:`~tt_envs.control.table.controller_table`). So a new law is its file here and one gains entry per
robot that offers it (``tests/test_controller_table.py`` adds one from ``tests/fixtures/laws``).

The package's laws: :class:`HybridControl` (HC, paper Eq. 4, with its position and force variants),
:class:`TargetTrackingSerial` (TT on a serial arm, Eq. 5) and :class:`TargetTrackingParallel` (TT on a
parallel robot, Eq. 6). Their shared base and nomenclature: :mod:`tt_envs.control.law`.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Mapping
from types import MappingProxyType

from tt_envs.control.law import Law, selection_matrix, validate_delta
from tt_envs.control.laws.hybrid import HybridControl
from tt_envs.control.laws.target_tracking_parallel import TargetTrackingParallel
from tt_envs.control.laws.target_tracking_serial import TargetTrackingSerial

__all__ = ["HybridControl", "Law", "TargetTrackingParallel", "TargetTrackingSerial", "catalogue",
           "selection_matrix", "validate_delta"]

_FOUND: dict[tuple[str, ...], Mapping[str, type[Law]]] = {}


def catalogue() -> Mapping[str, type[Law]]:
    """Every law of this package by its ``name``: the :class:`Law` subclasses defined in its modules.

    Read from the package's folders (``__path__``) on first use, then memoised per set of folders, so a
    law file dropped in (or a folder added to ``__path__``, as the tests do) is found without an import
    anywhere else. Two laws of one name are refused, naming both files.
    """
    key = tuple(__path__)
    found = _FOUND.get(key)
    if found is not None:
        return found
    laws: dict[str, type[Law]] = {}
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__name__}.{info.name}")
        for value in vars(module).values():
            if not (isinstance(value, type) and issubclass(value, Law) and value.__module__ == module.__name__):
                continue
            if not value.name:
                raise TypeError(f"{module.__file__}: {value.__name__} has no name (its catalogue key)")
            other = laws.get(value.name)
            if other is not None:
                raise TypeError(f"two laws named {value.name!r}: {other.__module__}.{other.__name__} and "
                                f"{module.__name__}.{value.__name__}")
            laws[value.name] = value
    found = _FOUND[key] = MappingProxyType(laws)
    return found
