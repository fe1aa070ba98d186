"""One number grammar for everything a person types (issue 21, item 5): decimal digits in
ASCII, an optional sign, an optional fraction and exponent. ``010`` is ten (never octal),
``1_0`` and ``٣`` are not numbers, ``1e300`` is a number (finite), ``nan`` and ``inf``
are not finite. Python's ``int()``/``float()`` and YAML 1.1 each get some of these wrong
for a person: ``int("1_0") == 10``, YAML reads ``010`` as 8 and ``1e300`` as a string."""
from __future__ import annotations

import math
import re

INTEGER = re.compile(r"[+-]?[0-9]+\Z", re.ASCII)
REAL = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z", re.ASCII)
#: Integers this long are refused before Python spends time on them.
MAX_DIGITS = 400


class NumberError(ValueError):
    """Text that is not a number of the grammar; the message is a phrase ('is not ...')."""


def parse_integer(text: str) -> int:
    """A whole number: optional sign and ASCII digits, decimal (NumberError otherwise)."""
    s = text.strip()
    if not INTEGER.match(s):
        raise NumberError(f"{_short(text)} is not a whole number")
    if len(s) > MAX_DIGITS:
        raise NumberError(f"{_short(text)} is too large")
    return int(s, 10)


def parse_real(text: str) -> float:
    """A finite decimal number, exponent allowed (``1e300``); NumberError otherwise."""
    s = text.strip()
    if not REAL.match(s):
        raise NumberError(f"{_short(text)} is not a number")
    value = float(s)
    if not math.isfinite(value):
        raise NumberError(f"{_short(text)} is not a finite number")
    return value


def parse_number(text: str) -> int | float:
    """An int when the text is a whole number, else a float (NumberError if neither)."""
    s = text.strip()
    return parse_integer(s) if INTEGER.match(s) else parse_real(s)


def _short(text: str) -> str:
    return repr(text) if len(text) <= 40 else repr(text[:37] + "...")


def yaml_loader():
    """A yaml SafeLoader whose plain scalars are numbers by this grammar only (``010`` is
    10, ``1e300`` a float, ``1_0`` and ``0x10`` strings); the rest is YAML as usual."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    int_tag, float_tag = "tag:yaml.org,2002:int", "tag:yaml.org,2002:float"
    Loader.yaml_implicit_resolvers = {
        key: [(tag, rx) for tag, rx in resolvers if tag not in (int_tag, float_tag)]
        for key, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    Loader.add_implicit_resolver(int_tag, re.compile(INTEGER.pattern, re.ASCII),
                                 list("+-0123456789"))
    Loader.add_implicit_resolver(float_tag, re.compile(REAL.pattern, re.ASCII),
                                 list("+-.0123456789"))

    def construct_int(loader, node):
        return parse_integer(loader.construct_scalar(node))

    def construct_float(loader, node):
        text = loader.construct_scalar(node)
        if INTEGER.match(text.strip()):
            return parse_integer(text)
        return parse_real(text)

    Loader.add_constructor(int_tag, construct_int)
    Loader.add_constructor(float_tag, construct_float)
    return Loader
