"""Dotted-key checks of YAML data against dataclasses: unknown keys and wrong types.

The same rules as the scenario files (:mod:`fallctl.config`), for any dataclass schema and
any error class, so that robot files report ``limbs.lh.contact.patch_m[1]`` the way
scenarios report ``push.forse_N``. Supports nested dataclasses, ``list[X]``,
``dict[str, X]``, ``X | None``, float (YAML ints and ``1e5`` strings accepted), int, bool, str.
"""

from __future__ import annotations

import dataclasses
import types
import typing

from fallctl.errors import FallctlError


def check_schema(schema, data, path: str, error: type[FallctlError], what: str) -> None:
    """Raise ``error`` naming the dotted key of the first unknown key or wrong type.

    Parameters
    ----------
    schema : type
        A dataclass type.
    data : object
        The parsed YAML mapping.
    path : str
        Dotted key of ``data`` ("" at the top).
    error : type
        The FallctlError subclass to raise.
    what : str
        What the file is, for messages ("robot file", "scenario").
    """
    if not isinstance(data, dict):
        raise error(f"{what} key '{path or '<top>'}': expected a mapping, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(schema)}
    hints = typing.get_type_hints(schema)
    required = [
        f.name
        for f in fields.values()
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    for key in required:
        if key not in data:
            where = f"{path}.{key}" if path else key
            raise error(f"{what} key '{where}' is missing")
    for key, value in data.items():
        where = f"{path}.{key}" if path else str(key)
        if key not in fields:
            raise error(f"unknown {what} key '{where}'; valid keys here: {', '.join(fields)}")
        check_type(hints[key], value, where, error, what)


def check_type(hint, value, where: str, error: type[FallctlError], what: str) -> None:
    """Raise ``error`` if ``value`` does not match the type ``hint`` (see :func:`check_schema`)."""
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        check_schema(hint, value, where, error, what)
    elif origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is not None:
            check_type(args[0], value, where, error, what)
    elif origin is list:
        if not isinstance(value, list):
            raise error(f"{what} key '{where}': expected a list, got {value!r}")
        (item,) = typing.get_args(hint)
        for i, v in enumerate(value):
            check_type(item, v, f"{where}[{i}]", error, what)
    elif origin is dict:
        if not isinstance(value, dict):
            raise error(f"{what} key '{where}': expected a mapping, got {value!r}")
        _, item = typing.get_args(hint)
        for k, v in value.items():
            check_type(item, v, f"{where}.{k}", error, what)
    else:
        _check_scalar(hint, value, where, error, what)


def _check_scalar(hint, value, where, error, what) -> None:
    expected = {float: "a number", int: "an integer", bool: "true/false", str: "a string"}
    if hint not in expected:
        return
    ok = {
        float: _is_number(value),
        int: isinstance(value, int) and not isinstance(value, bool),
        bool: isinstance(value, bool),
        str: isinstance(value, str),
    }[hint]
    if not ok:
        raise error(f"{what} key '{where}': expected {expected[hint]}, got {value!r}")


def _is_number(value) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float)):
        return True
    if isinstance(value, str):
        # YAML 1.1 reads 1e9 (no dot) as a string; accept what float() reads.
        try:
            float(value)
        except ValueError:
            return False
        return True
    return False


def build(schema, data):
    """Instantiate ``schema`` from checked data (nested dataclasses, lists, dicts, floats)."""
    hints = typing.get_type_hints(schema)
    return schema(**{key: _build_value(hints[key], value) for key, value in data.items()})


def _build_value(hint, value):
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        return build(hint, value)
    if origin in (typing.Union, types.UnionType):
        if value is None:
            return None
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        return _build_value(args[0], value)
    if origin is list:
        (item,) = typing.get_args(hint)
        return [_build_value(item, v) for v in value]
    if origin is dict:
        _, item = typing.get_args(hint)
        return {str(k): _build_value(item, v) for k, v in value.items()}
    if hint is float:
        return float(value)
    return value
