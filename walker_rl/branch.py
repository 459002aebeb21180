"""Branching a run: a copy of a saved run that continues with other schedule settings.

    python -m walker_rl.branch SOURCE_RUN NEW_RUN schedule.walking_lr=null [key=value ...]
    python train.py resume=NEW_RUN

A paired experiment asks what one setting does from a given point on. Two fresh runs that
differ only by, say, ``schedule.walking_lr`` replay the same episodes until the option first
acts, which doubles the cost of that shared start. A branch starts from the shared state
instead: ``NEW_RUN`` gets ``SOURCE_RUN``'s logs, checkpoints and replay buffer dump, with the
given keys changed in the config that ``checkpoints/last.pt`` (and ``best.pt``) and
``config.yaml`` record, and ``branch.json`` saying where it came from. ``python train.py
resume=NEW_RUN`` then continues it as any interrupted run; ``SOURCE_RUN`` is left as it was
and can be resumed too, so both sides of the pair continue from the same checkpoint.

Only keys under ``schedule.`` (and those a resume may change anyway) may be changed: they
leave the networks, optimisers and replay buffer as they are. What the run has already
recorded stays: a schedule that has fired keeps its start episode, and a walking cap already
applied (``summary.json``'s ``walking_episode``) cannot be taken back, so changing
``schedule.walking_*`` after it is refused. Bad input is one line on stderr and exit code 2;
nothing is written then.
"""

from __future__ import annotations

import json
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from walker_rl.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from walker_rl.config import ConfigError
from walker_rl.config_loading import load_train_config
from walker_rl.resume import MAY_CHANGE, assign, lookup, own_value, parse_overrides
from walker_rl.run_files import RunFiles

BRANCHABLE_PREFIX = "schedule."
# a branch gets its own evaluation and Hydra records (.hydra*), not the source's
NOT_COPIED = ("eval",)


def _check_keys(changes: dict[str, Any], config: dict[str, Any], walking_episode: Any) -> None:
    for key in changes:
        if not (key.startswith(BRANCHABLE_PREFIX) or key in MAY_CHANGE):
            raise ConfigError(
                f"{key}: a branch may change only keys under {BRANCHABLE_PREFIX!r} "
                f"(and {', '.join(MAY_CHANGE)})"
            )
        if own_value(config, key) is KeyError:
            raise ConfigError(f"{key}: the run's config has no such key")
        if key.startswith("schedule.walking_") and walking_episode is not None:
            raise ConfigError(
                f"{key}: the run's walking cap already applied after episode "
                f"{walking_episode}; branch from a run saved before it"
            )


def _changed_config(config: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    changed = json.loads(json.dumps(config))  # a deep copy of plain data
    for key, value in changes.items():
        assign(changed, key, value)
    load_train_config({**changed, "resume": None})  # checks every value, one line if bad
    return changed


def branch_run(source: str | Path, target: str | Path, overrides: Sequence[str]) -> dict:
    """Copies run ``source`` into ``target`` with ``overrides`` (``["key=value", ...]``)
    applied to its recorded config; returns what ``target/branch.json`` records.

    Raises ``ConfigError`` or ``CheckpointError`` (one line) before writing anything when
    ``source`` holds no checkpoint, ``target`` already holds a run, or a key or value is not
    allowed.

    Example::

        >>> branch_run("results/run/seed0", "results/run_capped/seed0",
        ...            ["schedule.walking_lr=0.0001"])  # doctest: +SKIP
    """
    source, target = Path(source), Path(target)
    last = RunFiles(source).last
    if not last.is_file():
        raise ConfigError(f"{source}: no checkpoints/last.pt, nothing to branch from")
    if target.exists() and any(target.iterdir()):
        raise ConfigError(f"{target}: not empty; a branch goes into a new directory")
    changes = parse_overrides(overrides)
    if not changes:
        raise ConfigError("no key=value given: a branch changes at least one setting")
    state = load_checkpoint(last)
    _check_keys(changes, state["config"], state["summary"].get("walking_episode"))
    changed = _changed_config(state["config"], changes)  # checked before anything is written
    record = {
        "source": str(source.resolve()),
        "episode": state["summary"]["episodes"],
        "frames": state["progress"]["frames"],
        "changed": {
            key: [own_value(state["config"], key), value] for key, value in changes.items()
        },
    }

    shutil.copytree(source, target, dirs_exist_ok=True, ignore=_not_copied(source))
    save_checkpoint(RunFiles(target).last, {**state, "config": changed})
    best = RunFiles(target).best
    if best.is_file():
        saved = load_checkpoint(best)
        save_checkpoint(best, {**saved, "config": _changed_config(saved["config"], changes)})
    config_yaml = target / "config.yaml"
    if config_yaml.is_file():
        recorded = yaml.safe_load(config_yaml.read_text())
        for key, value in changes.items():
            if lookup(recorded, key.rpartition(".")[0]) is not KeyError:
                assign(recorded, key, value)
        config_yaml.write_text(yaml.safe_dump(recorded, sort_keys=False))
    (target / "branch.json").write_text(json.dumps(record, indent=2) + "\n")
    return record


def _not_copied(source: Path):
    def ignore(directory: str, names: list[str]) -> list[str]:
        if Path(directory) != source:
            return []
        return [name for name in names if name in NOT_COPIED or name.startswith(".hydra")]

    return ignore


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 3 or any("=" in arg for arg in args[:2]):
        print(
            "usage: python -m walker_rl.branch SOURCE_RUN NEW_RUN key=value [key=value ...]",
            file=sys.stderr,
        )
        return 2
    try:
        record = branch_run(args[0], args[1], args[2:])
    except (ConfigError, CheckpointError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(
        f"branched {args[0]} at episode {record['episode']} into {args[1]}; "
        f"continue it with: python train.py resume={args[1]}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
