"""Dataclass configs loaded from TOML, validated on load with messages naming the bad key.

Used by every room (aircraft profiles, env configs, learners): it sits below them all.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


class ConfigError(ValueError):
    """A config file or table is wrong; the message names the key and what is allowed."""


def load_toml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"config file {str(path)!r} does not exist")
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from exc


def _prefixed(source: str | Path | None, message: str) -> str:
    return f"{source}: {message}" if source else message


def config_table(doc: typing.Mapping[str, Any], key: str,
                 source: str | Path | None = None) -> dict[str, Any]:
    """``doc[key]`` as a dict (``{}`` when absent); ``ConfigError`` when it is not a table."""
    value = doc.get(key, {})
    if not isinstance(value, dict):
        raise ConfigError(_prefixed(
            source, f"{key} must be a table ([{key}]), got {type(value).__name__}"))
    return dict(value)


def check_top_level_keys(doc: typing.Mapping[str, Any], allowed: frozenset[str], trainer: str,
                         source: str | Path | None = None) -> None:
    """``ConfigError`` naming the first top-level key a ``trainer`` config does not know."""
    unknown = sorted(set(doc) - allowed - {"trainer"})
    if unknown:
        raise ConfigError(_prefixed(
            source, f"unknown top-level key {unknown[0]!r} for trainer {trainer!r}; "
            f"known keys: {', '.join(sorted(allowed | {'trainer'}))}"))


def _coerce(value: Any, annotation: Any, where: str) -> Any:
    origin = typing.get_origin(annotation)
    if dataclasses.is_dataclass(annotation):
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a table, got {type(value).__name__}")
        return from_dict(annotation, value, where)
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    if origin in (tuple, list):
        args = typing.get_args(annotation)
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        item_type = args[0] if args else Any
        items = [_coerce(v, item_type, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if value is None:
            return None
        last: ConfigError | None = None
        for a in args:
            try:
                return _coerce(value, a, where)
            except ConfigError as exc:
                last = exc
        assert last is not None
        raise last
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a table, got {value!r}")
        return dict(value)
    return value


def from_dict(cls: type[T], data: dict[str, Any], where: str = "") -> T:
    """Build dataclass ``cls`` from a TOML table; unknown keys and bad types are errors."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    prefix = f"{where}." if where else ""
    if unknown:
        raise ConfigError(
            f"unknown key {prefix + unknown[0]!r} (allowed: {', '.join(sorted(fields))})"
        )
    kwargs = {k: _coerce(v, hints[k], f"{prefix}{k}") for k, v in data.items()}
    try:
        return cls(**kwargs)
    except TypeError as exc:  # a required key is missing
        raise ConfigError(f"{where or cls.__name__}: {exc}") from exc


def check_range(
    where: str,
    value: float,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
) -> None:
    """Raise :class:`ConfigError` unless ``low <= value <= high`` (``low < value`` if open)."""
    bad_low = low is not None and (value <= low if low_open else value < low)
    bad_high = high is not None and value > high
    if bad_low or bad_high:
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        bracket = "(" if low_open else "["
        raise ConfigError(f"{where} = {value!r} is out of range {bracket}{lo}, {hi}]")
