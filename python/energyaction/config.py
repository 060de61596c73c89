"""Experiment config files: TOML (``tomllib``; ``tomli`` on Python < 3.11) or YAML (when PyYAML is
installed), validated into the package's dataclasses.

    # study.toml: keys are ExperimentConfig fields (energyaction experiment --help)
    bimanual_tasks = ["coordinated_lift_ball", "coordinated_push_box"]
    demos = [5, 20]
    seeds = 3            # a count (seeds 0..2) or a list of seeds
    episodes = 25
    methods = ["joint", "full", "full[ddpm+flow]"]

    energyaction experiment --config study.toml --episodes 5 --out runs/quick   # flags override the file

Unknown keys and values of the wrong type raise ValueError naming the key (and the file); value
checks are the dataclass's own (``ExperimentConfig.__post_init__``).
"""
from __future__ import annotations

import dataclasses
import typing
from pathlib import Path
from typing import Any, Dict, Mapping, Type, TypeVar

T = TypeVar("T")

__all__ = ["read_config_file", "dataclass_from_mapping"]


def read_config_file(path) -> Dict[str, Any]:
    """The mapping in a ``.toml``, ``.yaml`` or ``.yml`` file (OSError naming the path when it
    cannot be read, ValueError when it does not parse or is not a mapping)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".yaml", ".yml"):
        raise ValueError(f"config: expected a .toml, .yaml or .yml file, got {path}")
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise OSError(f"config: cannot read {path}: {e.strerror or e}") from None
    if suffix == ".toml":
        try:
            import tomllib
        except ImportError:  # Python < 3.11
            try:
                import tomli as tomllib
            except ImportError:
                raise ValueError(f"config: reading {path} needs Python >= 3.11 or `pip install tomli`") from None
        try:
            data = tomllib.loads(raw.decode("utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise ValueError(f"config: {path} is not valid TOML: {e}") from None
    elif suffix in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:
            raise ValueError(f"config: reading {path} needs PyYAML (`pip install pyyaml`), or use TOML") from None
        try:
            data = yaml.safe_load(raw.decode("utf-8"))
        except (yaml.YAMLError, UnicodeDecodeError) as e:
            raise ValueError(f"config: {path} is not valid YAML: {e}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ValueError(f"config: {path} must hold a mapping of settings, got {type(data).__name__}")
    return data


def _type_name(tp) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _coerce(key: str, tp, value):
    """``value`` checked against the annotation ``tp`` (ints accepted for floats)."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is typing.Union:
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(key, a, value)
            except ValueError as e:
                errors.append(str(e))
        raise ValueError(errors[0] if errors else f"{key}: expected {_type_name(tp)}, got {value!r}")
    if origin in (list, tuple, typing.Sequence) or tp in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{key}: expected a list, got {type(value).__name__} {value!r}")
        inner = args[0] if args else Any
        return [_coerce(f"{key}[{i}]", inner, v) for i, v in enumerate(value)]
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{key}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{key}: expected an integer, got {type(value).__name__} {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{key}: expected a number, got {type(value).__name__} {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ValueError(f"{key}: expected a string, got {type(value).__name__} {value!r}")
        return value
    if origin in (dict, Mapping, typing.Mapping) or tp in (dict,):
        if not isinstance(value, dict):
            raise ValueError(f"{key}: expected a table/mapping, got {type(value).__name__}")
        return value
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ValueError(f"{key}: expected a table of {tp.__name__} settings, got {type(value).__name__}")
        return dataclass_from_mapping(tp, value, where=f"{key}.")
    return value


def dataclass_from_mapping(cls: Type[T], mapping: Mapping[str, Any], where: str = "") -> T:
    """``cls(**mapping)`` after checking every key is a field of ``cls`` and every value has the
    field's type (ValueError naming ``<where><key>``); the dataclass validates the values."""
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = [k for k in mapping if k not in names]
    if unknown:
        raise ValueError(f"{where}{unknown[0]}: unknown setting (valid: {', '.join(names)})")
    kw = {k: _coerce(f"{where}{k}", hints.get(k, Any), v) for k, v in mapping.items()}
    try:
        return cls(**kw)
    except TypeError as e:
        raise ValueError(f"{where.rstrip('.') or cls.__name__}: {e}") from None
