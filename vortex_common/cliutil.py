"""Shared plumbing of the console tools: one-line errors with exit code 2, number parsing."""
from __future__ import annotations

import argparse
import os
import sys
from typing import Callable, Sequence

import numpy as np

#: Exit code for a user mistake (bad numbers, a duplicate waypoint, a missing file), as argparse uses.
EXIT_USAGE = 2


class ArgumentParser(argparse.ArgumentParser):
    """argparse that raises ValueError instead of printing the usage, so that :func:`run_cli`
    reports a bad option in one line like every other mistake (``--help`` still works)."""

    def error(self, message: str):  # type: ignore[override]
        raise ValueError(message)


def run_cli(prog: str, main: Callable[[Sequence[str] | None], int],
            argv: Sequence[str] | None = None) -> int:
    """Run ``main(argv)``; a ValueError (every domain error subclasses it) or OSError becomes
    ``prog: error: <message>`` on stderr and exit code 2, never a traceback. A closed pipe on
    stdout (``| head``) ends the tool quietly with 1."""
    try:
        return main(argv)
    except BrokenPipeError:
        # the reader went away (``vortex-bag info FILE | head``): stop quietly, as cat does;
        # stdout is pointed at /dev/null so that the interpreter's final flush cannot fail too
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except (ValueError, OSError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"{prog}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


def parse_floats(text: str, n: int | None, what: str) -> np.ndarray:
    """Parse ``"a,b,c"`` into a finite float array of length ``n`` (any length if None).

    Raises ValueError naming ``what`` and the offending text.
    """
    parts = [p.strip() for p in text.split(",")]
    try:
        values = np.array([float(p) for p in parts], dtype=float)
    except ValueError:
        raise ValueError(f"{what}: '{text}' is not a comma-separated list of numbers") from None
    if n is not None and values.size != n:
        raise ValueError(f"{what}: '{text}' has {values.size} numbers, expected {n}")
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{what}: '{text}' contains NaN or infinity")
    return values


def parse_indices(text: str, upper: int, what: str) -> tuple[int, ...]:
    """Parse ``"i,j"`` into distinct integers in ``[0, upper)``."""
    if not text.strip():
        return ()
    out = []
    for part in text.split(","):
        try:
            k = int(part.strip())
        except ValueError:
            raise ValueError(f"{what}: '{part.strip()}' is not an integer") from None
        if not 0 <= k < upper:
            raise ValueError(f"{what}: {k} is out of range 0..{upper - 1}")
        if k in out:
            raise ValueError(f"{what}: {k} given twice")
        out.append(k)
    return tuple(out)
