"""Ranges for config dataclasses, and the one validator that checks them (dependency-free: no JAX, no OmegaConf).

A config class declares each field's default and range in one place, e.g. `lr: float = positive(2.5e-4)`; the range
rides in the field's metadata. `validate(cls, obj, where)` walks a config tree (nested dataclasses) and raises a
`ConfigError` naming the key, what was expected and what was found. `obj` may be an instance of `cls` or anything
that exposes the same attributes (`evil.params` validates the merged OmegaConf tree before instantiating it).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import field


class ConfigError(ValueError):
    """A config problem, phrased for the user: file, key, expected, found."""


def _check(default, **rule):
    return field(default=default, metadata={"check": rule})


def positive(default):
    return _check(default, min=0, strict=True)


def at_least(default, lo):
    return _check(default, min=lo)


def unit(default, strict_low=False):
    return _check(default, min=0, max=1, strict=strict_low)


def one_of(default, choices):
    return _check(default, choices=tuple(choices))


def even(default):
    return _check(default, min=2, even=True)


def _check_value(rule: dict, value, where: str, key: str) -> None:
    found = f"got {value!r}"
    if "choices" in rule and value not in rule["choices"]:
        raise ConfigError(f"{where}: key '{key}': expected one of {list(rule['choices'])}, {found}")
    if isinstance(value, int | float) and not isinstance(value, bool):
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{where}: key '{key}': expected a finite number, {found}")
        lo, hi = rule.get("min"), rule.get("max")
        if lo is not None and (value < lo or (rule.get("strict") and value <= lo)):
            op = ">" if rule.get("strict") else ">="
            raise ConfigError(f"{where}: key '{key}': expected a value {op} {lo}, {found}")
        if hi is not None and value > hi:
            raise ConfigError(f"{where}: key '{key}': expected a value <= {hi}, {found}")
        if rule.get("even") and value % 2:
            raise ConfigError(f"{where}: key '{key}': expected an even number (antithetic pairs), {found}")


def validate(cls: type, obj, where: str, path: str = "", show=None) -> None:
    """Check every field of `obj` (laid out as dataclass `cls`) against its range, depth first in field order.

    Every number must be finite, ranged or not. `show(key)`, if given, is how a key is named in the message
    (`evil.params` names a value a profile sets by its line in that profile)."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        value = getattr(obj, f.name)
        key = f"{path}{f.name}"
        sub = hints[f.name]
        if dataclasses.is_dataclass(sub):
            validate(sub, value, where, key + ".", show)
            continue
        _check_value(f.metadata.get("check", {}), value, where, show(key) if show else key)
