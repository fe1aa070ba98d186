"""Argument types shared by the subcommands: every number a user types has a range.

``bounded(lo, hi)`` is an argparse ``type``: a value that is not a number, not finite or
outside the interval is an argparse error naming the option and the interval, so
``--rate nan`` or ``--rate 1e9`` costs one line, not a traceback or a machine's memory.
"""
from __future__ import annotations

import argparse
import math
from typing import Callable


def bounded(lo: float, hi: float, *, integer: bool = False, lo_open: bool = False,
            unit: str = "") -> Callable[[str], float]:
    """An argparse type accepting numbers in [lo, hi] (``(lo, hi]`` with ``lo_open``)."""
    interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]" + (f" {unit}" if unit else "")

    def parse(text: str):
        from morphoarms_ros.numbers import INTEGER, REAL, parse_integer, parse_real

        # the suite's one number grammar: 010 is ten, 1_0 is no number, 1e300 is finite
        if integer and not INTEGER.match(text.strip()):
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer")
        if not integer and not REAL.match(text.strip()):
            if text.strip().lower().lstrip("+-") in ("nan", "inf", "infinity"):
                raise argparse.ArgumentTypeError(f"{text} is not a finite number")
            raise argparse.ArgumentTypeError(f"{text!r} is not a number")
        try:
            value = parse_integer(text) if integer else parse_real(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number")
        if value < lo or value > hi or (lo_open and value == lo):
            raise argparse.ArgumentTypeError(f"{text} is outside {interval}")
        return value

    parse.__name__ = "integer" if integer else "number"  # argparse names the type in errors
    return parse


def integer() -> Callable[[str], int]:
    """An argparse type for an integer in the suite's number grammar (``010`` is ten,
    ``1_0`` and ``0x10`` are no integer); its range is the command's to check."""
    return bounded(-math.inf, math.inf, integer=True)


def real() -> Callable[[str], float]:
    """An argparse type for a finite number in the suite's number grammar; its range is
    the command's to check."""
    return bounded(-math.inf, math.inf)


def nonempty(kind: str = "path") -> Callable[[str], str]:
    """An argparse type for a path or URL that may not be empty or blank (``--json ""`` is
    a mistake, not "no file")."""
    def parse(text: str) -> str:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"the {kind} is empty")
        return text

    parse.__name__ = kind
    return parse


class HelpFormatter(argparse.HelpFormatter):
    """States each option's default once: appended as ``(default: X)`` unless the help
    already speaks of it, or there is none to state (None, False, an empty list)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if ("default" in text.lower() or "%(default)" in text or default is None
                or default is False or default == [] or default is argparse.SUPPRESS
                or not action.option_strings and action.nargs in ("+", "*")):
            return text
        return f"{text} (default: %(default)s)"


class ExamplesFormatter(HelpFormatter, argparse.RawDescriptionHelpFormatter):
    """:class:`HelpFormatter` that keeps the description's and the epilog's line breaks
    (for examples)."""


class Parser(argparse.ArgumentParser):
    """Every morphoarms parser and subparser formats help the same way (a command may
    choose :class:`ExamplesFormatter`)."""

    def __init__(self, *args, **kwargs):
        chosen = kwargs.get("formatter_class")
        if not (isinstance(chosen, type) and issubclass(chosen, HelpFormatter)):
            kwargs["formatter_class"] = HelpFormatter
        super().__init__(*args, **kwargs)
