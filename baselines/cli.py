"""What every command line of the project shares: one-line failures (exit code 2) and output checks.

A CLI checks everything it can before its first episode: arguments, every file it reads, and that
its output folder can be created and written. A failure is one line on stderr, ``PROG: message``,
exit code 2, never a traceback (argparse's own usage errors included).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path
from typing import NoReturn

from tt_envs.validation import is_integer, one_line


class OutputDirError(ValueError):
    """An output folder that cannot be created or written; the message names it and why."""


class OneLineArgumentParser(argparse.ArgumentParser):
    """``argparse`` that reports a bad argument on one line (``PROG: error: ...; see PROG --help``), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def fail(prog: str, message: object) -> int:
    """Print ``PROG: message`` on one line to stderr; returns 2 (the exit code of every refused input)."""
    print(f"{prog}: {one_line(message)}", file=sys.stderr)
    return 2


def non_negative_int(text: str | int) -> int:
    """argparse type: an integer >= 0 (a seed, a count). ``main(argv)`` called from Python may pass the
    number itself: an int or a NumPy integer, never a bool or a float (:func:`tt_envs.validation.is_integer`)."""
    if not isinstance(text, str):
        if not is_integer(text):
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer (int or NumPy integer, not a bool or a "
                                             "float)")
        text = str(int(text))
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} must be >= 0")
    return value


def positive_int(text: str) -> int:
    value = non_negative_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be >= 1")
    return value


def check_output_dir(path: str | os.PathLike, what: str = "--out") -> Path:
    """Raise :class:`OutputDirError` unless ``path`` is a folder, or can be created as one, and is writable.

    Nothing is created: the nearest existing ancestor must be a folder that accepts a new file (tried
    with a temporary file, which also catches read-only file systems; ``os.access`` alone says yes to
    root in a ``chmod``-read-only folder, where writing indeed works).
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputDirError(f"{what} {str(p)!r} is a file, not a folder")
    anc = p.absolute()
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise OutputDirError(f"{what} {str(p)!r} cannot be created: {str(anc)!r} is a file, not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise OutputDirError(f"{what} {str(p)!r} is not writable: {str(anc)!r} is read-only for this user")
    try:
        fd, tmp = tempfile.mkstemp(dir=anc, prefix=".tt-write-check-")
    except OSError as exc:
        raise OutputDirError(f"{what} {str(p)!r} is not writable: cannot create a file in {str(anc)!r} "
                             f"({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(tmp)
    return p
