"""The one loader of the project's configuration dataclasses: nested dict <-> frozen dataclass.

:func:`from_dict` builds a (frozen) dataclass from a plain mapping such as a parsed YAML
file: nested dataclass fields recurse, lists become tuples where the field is a tuple,
integers become floats where the field is a float, and an unknown key raises one
``ValueError`` naming it (dotted for nested sections: ``bc.epochz``) and the allowed keys.
:func:`to_dict` is the inverse (tuples become lists), :func:`merge` lays one mapping over
another. Values are checked by the dataclasses themselves (:mod:`excav_gym.validate`).
"""

from __future__ import annotations

import dataclasses
import os
import types
import typing
from collections.abc import Mapping
from functools import cache
from pathlib import Path
from typing import Any, TypeVar

__all__ = ["from_dict", "merge", "to_dict"]

T = TypeVar("T")


@cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _options(hint: Any) -> tuple[Any, ...]:
    """The members of a union hint (``X | None``), else ``(hint,)``."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return typing.get_args(hint)
    return (hint,)


def _convert(hint: Any, value: Any, key: str) -> Any:
    options = _options(hint)
    for h in options:
        if dataclasses.is_dataclass(h) and isinstance(h, type):
            if isinstance(value, h):
                return value
            if value is not None or type(None) not in options:
                return from_dict(h, value, key + ".")
    if isinstance(value, list) and any(typing.get_origin(h) is tuple or h is tuple for h in options):
        return tuple(value)
    if float in options and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def from_dict(cls: type[T], data: Mapping[str, Any] | None, prefix: str = "") -> T:
    """The dataclass ``cls`` from the mapping ``data`` (``None``: the defaults).

    ``prefix`` is prepended to key names in errors (the section's dotted path).
    """
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ValueError(f"{prefix.rstrip('.') or cls.__name__} must be a mapping, not {data!r}")
    names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    hints = _hints(cls)
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key not in names:
            raise ValueError(
                f"unknown key {prefix + str(key)!r} for {cls.__name__}; allowed: "
                f"{', '.join(sorted(names))}"
            )
        kwargs[key] = _convert(hints[key], value, prefix + key)
    return cls(**kwargs)


def load_yaml(cls: type[T], path: str | os.PathLike | None) -> T:
    """The dataclass ``cls`` from the YAML file ``path`` over its defaults (``None``: the
    defaults); a one-line ``ValueError`` naming a missing or unreadable file or a bad key."""
    import yaml

    if path is None:
        return cls()
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"config file {p} does not exist")
    try:
        data = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"config file {p} is not valid YAML: {first}") from None
    try:
        return from_dict(cls, data)
    except (ValueError, TypeError) as err:
        raise ValueError(f"config file {p}: {err}") from None


def to_dict(cfg: Any) -> dict[str, Any]:
    """Plain (YAML-ready) nested dict of a dataclass: tuples become lists."""
    return {f.name: _plain(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)}


def _plain(v: Any) -> Any:
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return to_dict(v)
    if isinstance(v, tuple | list):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v


def merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` laid on it, nested mappings merged key by key."""
    out = dict(base)
    for k, v in over.items():
        out[k] = merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out
