"""Configuration files and command-line overrides, validated into dataclasses (never ``eval``).

A config file is TOML (``.toml``) or YAML (``.yaml``/``.yml``) holding a flat table of field
names and values; a command-line override is ``FIELD=VALUE`` text. Both are checked against
the target dataclass: an unknown field fails with the list of valid ones, a value of the wrong
type fails naming the field and the type it expects.
"""

from __future__ import annotations

import dataclasses
import tomllib
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

ConfigT = TypeVar("ConfigT")

_TRUE = {"true", "yes", "on", "1"}
_FALSE = {"false", "no", "off", "0"}


def load_config_file(path: str | Path) -> dict[str, Any]:
    """Read a TOML or YAML file into a dict.

    :raises ValueError: for an unknown extension, a parse error, or a top level that is not a table.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"config file {str(path)!r} does not exist")
    text = path.read_text()
    try:
        if path.suffix == ".toml":
            data = tomllib.loads(text)
        elif path.suffix in (".yaml", ".yml"):
            data = yaml.safe_load(text) or {}
        else:
            raise ValueError(f"config file {str(path)!r}: use a .toml, .yaml or .yml file")
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as error:
        raise ValueError(f"config file {str(path)!r} does not parse: {error}") from error
    if not isinstance(data, dict):
        raise ValueError(
            f"config file {str(path)!r} must hold a table of field = value, got {type(data).__name__}"
        )
    return data


def field_types(cls: type) -> dict[str, Any]:
    """The resolved type of every field of a dataclass."""
    hints = typing.get_type_hints(cls)
    return {field.name: hints[field.name] for field in dataclasses.fields(cls)}


def coerce(value: Any, annotation: Any, name: str) -> Any:
    """Check (and, for text from the command line, convert) ``value`` against ``annotation``.

    :raises ValueError: naming the field and the expected type.
    """
    origin = typing.get_origin(annotation)
    if annotation is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(annotation)
        is_none = value is None or (isinstance(value, str) and value.lower() in ("none", "null"))
        if is_none and type(None) in options:
            return None
        for option in options:
            if option is type(None):
                continue
            try:
                return coerce(value, option, name)
            except ValueError:
                continue
        raise ValueError(f"{name}: {value!r} matches none of {annotation}")
    if origin is typing.Literal:
        choices = typing.get_args(annotation)
        if value in choices:
            return value
        raise ValueError(f"{name}: {value!r} is not one of {list(choices)}")
    if origin is dict or annotation is dict:
        if isinstance(value, str):
            # YAML flow syntax from the command line, e.g. "{d_model: 32, n_layers: 2}"
            try:
                value = yaml.safe_load(value)
            except yaml.YAMLError as error:
                raise ValueError(f"{name}: {value!r} is not a mapping: {error}") from error
        if not isinstance(value, dict):
            raise ValueError(f"{name}: expected a mapping such as {{key: value}}, got {value!r}")
        return dict(value)
    if origin in (tuple, list):
        if isinstance(value, str):
            value = [part for part in value.replace("(", "").replace(")", "").split(",") if part.strip()]
        if not isinstance(value, list | tuple):
            raise ValueError(f"{name}: expected a list, got {value!r}")
        args = typing.get_args(annotation)
        item_type = args[0] if args else Any
        items = [coerce(item.strip() if isinstance(item, str) else item, item_type, name) for item in value]
        return tuple(items) if origin is tuple else items
    if annotation is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in _TRUE | _FALSE:
            return value.lower() in _TRUE
        raise ValueError(f"{name}: expected true or false, got {value!r}")
    if annotation is int:
        if isinstance(value, bool):
            raise ValueError(f"{name}: expected an integer, got {value!r}")
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, str):
            try:
                number = float(value.replace("_", ""))
            except ValueError:
                number = float("nan")
            if number.is_integer():
                return int(number)
        raise ValueError(f"{name}: expected an integer, got {value!r}")
    if annotation is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                pass
        raise ValueError(f"{name}: expected a number, got {value!r}")
    if annotation is str:
        if isinstance(value, str):
            return value
        raise ValueError(f"{name}: expected text, got {value!r}")
    if isinstance(annotation, type) and isinstance(value, annotation):
        return value
    raise ValueError(f"{name}: cannot set a field of type {annotation} from {value!r}")


def check_values(types: Mapping[str, Any], values: Mapping[str, Any], owner: str) -> dict[str, Any]:
    """``values`` checked against a table of names and annotations (and converted from text).

    :param owner: what the names belong to, for the messages
    :raises ValueError: for an unknown name (listing the valid ones) or a value of the wrong type.
    """
    unknown = sorted(set(values) - set(types))
    if unknown:
        raise ValueError(
            f"unknown option(s) {unknown} for {owner}; valid options: {', '.join(sorted(types))}"
        )
    return {name: coerce(value, types[name], name) for name, value in values.items()}


def checked_values(cls: type, values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` checked against the fields of the dataclass ``cls`` (:func:`check_values`)."""
    return check_values(field_types(cls), values, cls.__name__)


def build(cls: type[ConfigT], values: Mapping[str, Any]) -> ConfigT:
    """The dataclass ``cls`` made from a table of field values, each checked (:func:`checked_values`)."""
    return cls(**checked_values(cls, values))
