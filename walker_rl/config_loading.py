"""From Hydra's composed mapping to the typed configuration of ``walker_rl.config``.

``load_train_config`` / ``load_config`` build the dataclasses from a plain mapping, checking
every key and type (an unknown key or a wrong type is one line naming it);
``register_defaults`` gives Hydra the dataclasses' defaults and the resolvers that
``conf/config.yaml`` uses.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Iterable, Mapping
from typing import Any, TypeVar

from walker_rl.config import ConfigError, EvalConfig, TrainConfig

T = TypeVar("T")


def from_mapping(cls: type[T], data: Mapping[str, Any], prefix: str = "") -> T:
    """Builds dataclass ``cls`` from ``data``, checking keys and types; raises ConfigError."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(unknown_key_message(prefix, unknown[0], names))
    kwargs = {name: _convert(hints[name], data[name], f"{prefix}{name}") for name in data}
    return cls(**kwargs)


def unknown_key_message(prefix: str, key: str, names: Iterable[str]) -> str:
    """The one-line error for ``{prefix}{key}``, a key that is not one of ``names``."""
    return (
        f"{prefix}{key}: unknown key; allowed under {prefix.rstrip('.') or 'the top level'}: "
        f"{', '.join(sorted(names))}"
    )


def unknown_key_error(key: str, cls: type) -> str | None:
    """Why the dotted ``key`` (as typed on a command line) names no setting of dataclass
    ``cls``, or None if it does. Keys below a list or a free-form mapping are not checked."""
    prefix = ""
    for part in key.split("."):
        if not dataclasses.is_dataclass(cls):
            return None
        hints = typing.get_type_hints(cls)
        if part not in hints:
            return unknown_key_message(prefix, part, (f.name for f in dataclasses.fields(cls)))
        cls = _without_none(hints[part])
        prefix += f"{part}."
    return None


def _without_none(hint: Any) -> Any:
    """``X`` for ``X | None``; any other hint as it is."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        return options[0]
    return hint


def _convert(hint: Any, value: Any, key: str) -> Any:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return None if value is None else _convert(_without_none(hint), value, key)
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{key}={value}: must be a group of keys, not a single value")
        return from_mapping(hint, value, prefix=f"{key}.")
    if origin is list:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}={value}: must be a list, e.g. [400,300]")
        (item,) = typing.get_args(hint)
        return [_convert(item, v, f"{key}[{i}]") for i, v in enumerate(value)]
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}={value}: must be true or false")
        return value
    if hint is int:
        if isinstance(value, bool) or not (
            isinstance(value, int) or (isinstance(value, float) and value.is_integer())
        ):
            raise ConfigError(f"{key}={value}: must be an integer")
        return int(value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key}={value}: must be a number")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}={value}: must be a string")
        return value
    raise TypeError(f"unsupported config type {hint} for {key}")


def load_train_config(data: Mapping[str, Any]) -> TrainConfig:
    """The typed, checked training config from Hydra's resolved mapping."""
    return load_config(TrainConfig, data)


def load_config(cls: type[T], data: Mapping[str, Any]) -> T:
    """``cls`` (TrainConfig or EvalConfig) from Hydra's mapping; bad input -> ConfigError."""
    try:
        return from_mapping(cls, data)
    except ConfigError:
        raise
    except (TypeError, ValueError) as error:  # a check inside a nested __post_init__
        raise ConfigError(str(error)) from error


def register_defaults() -> None:
    """Makes the TrainConfig and EvalConfig defaults the Hydra configs ``train_defaults`` and
    ``eval_defaults``, the bases of ``conf/config.yaml`` and ``conf/eval/eval.yaml``.

    Stored as a plain mapping, so Hydra knows every key (any can be overridden from the
    command line) while the type and value checks stay here, with one-line messages.
    """
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    OmegaConf.register_new_resolver("first_of", _first_of, replace=True)
    OmegaConf.register_new_resolver("output_subdir", _output_subdir, replace=True)
    store = ConfigStore.instance()
    for name, cls in (("train_defaults", TrainConfig), ("eval_defaults", EvalConfig)):
        store.store(name=name, node=OmegaConf.to_container(OmegaConf.structured(cls)))


def is_set(value: Any) -> bool:
    """Whether a config or command-line value is given: not None, empty, ``None`` or ``null``.

    Examples:
        >>> [is_set(v) for v in ("runs/a", "null", "", None)]
        [True, False, False, False]
    """
    return value not in (None, "", "None", "null")


def _first_of(*values: Any) -> Any:
    """``${first_of:a,b}``: the first value that is set (run dir: resume=DIR or a new one)."""
    return next((v for v in values if is_set(v)), None)


# the start of the folder name a resume gives Hydra's record of it, beside the run's .hydra
RESUME_RECORD_PREFIX = ".hydra-resume-"


def _output_subdir(resume: Any, stamp: str) -> str:
    """Where Hydra writes its own files: .hydra, or a new folder beside it when resuming."""
    return ".hydra" if _first_of(resume) is None else f"{RESUME_RECORD_PREFIX}{stamp}"
