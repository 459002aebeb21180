"""docs/configuration.md is what config.py declares: every key, its default and its comment."""

import copy
import dataclasses

from walker_rl import config
from walker_rl.config_reference import DOC, render


def _keys(cls, prefix=""):
    for field in dataclasses.fields(cls):
        default = (
            field.default_factory()
            if field.default_factory is not dataclasses.MISSING
            else field.default
        )
        if dataclasses.is_dataclass(default):
            yield from _keys(type(default), f"{prefix}{field.name}.")
        else:
            yield f"{prefix}{field.name}"


def test_the_committed_reference_is_up_to_date():
    assert DOC.read_text() == render(), "run python -m walker_rl.config_reference"


def test_every_key_is_listed_with_a_meaning():
    rows = {
        line.split("|")[1].strip().strip("`"): line.split("|")[3].strip()
        for line in render().splitlines()
        if line.startswith("| `")
    }
    for key in [*_keys(config.TrainConfig), *_keys(config.EvalConfig)]:
        assert key in rows, key
        assert rows[key], f"{key} has no comment where it is declared in walker_rl/config.py"


def test_a_changed_default_shows_in_the_reference(monkeypatch):
    monkeypatch.setattr(
        config.AgentConfig, "__dataclass_fields__", dict(config.AgentConfig.__dataclass_fields__)
    )
    field = copy.copy(config.AgentConfig.__dataclass_fields__["gamma"])
    field.default = 0.5
    config.AgentConfig.__dataclass_fields__["gamma"] = field
    assert "| `agent.gamma` | `0.5` |" in render()
    assert DOC.read_text() != render()
