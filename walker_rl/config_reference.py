"""docs/configuration.md, written from the declarations in ``walker_rl/config.py``.

Every key's default and meaning are declared once, as a dataclass field and its comment;
this module turns them into the reference table, so that the document cannot drift from the
code (a test compares the committed file with a fresh rendering).

    python -m walker_rl.config_reference            # rewrites docs/configuration.md
    python -m walker_rl.config_reference --check    # exit 1 if the file is out of date
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import sys
from pathlib import Path
from typing import Any

from walker_rl import config

DOC = Path(__file__).resolve().parent.parent / "docs" / "configuration.md"

HEADER = """# Configuration reference

Generated from the declarations in [`walker_rl/config.py`](../walker_rl/config.py) by
`python -m walker_rl.config_reference`; a test fails when the two disagree. Every key can be
set on the command line (`python train.py agent.lr=0.001`); `python train.py --cfg job` prints
the composed config. Defaults here are the dataclasses'; the config groups of `conf/` (the
default `schedule=walker learner=walker` among them) set many of them for a run, so
`--cfg job` is the way to see what a run will use.
"""


def _field_comments(cls: type) -> dict[str, str]:
    """Each field's comment: the comment lines above it plus its trailing comment."""
    source = Path(config.__file__).read_text().splitlines()
    tree = ast.parse("\n".join(source))
    node = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls.__name__)
    comments: dict[str, str] = {}
    for statement in node.body:
        if not (isinstance(statement, ast.AnnAssign) and isinstance(statement.target, ast.Name)):
            continue
        above: list[str] = []
        line = statement.lineno - 2
        while line >= 0 and source[line].strip().startswith("#"):
            above.insert(0, source[line].strip().lstrip("#").strip())
            line -= 1
        text = source[statement.end_lineno - 1]
        trailing = text.split("  # ", 1)[1].strip() if "  # " in text else ""
        comments[statement.target.id] = " ".join(part for part in [*above, trailing] if part)
    return comments


def _default(field: dataclasses.Field) -> Any:
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return None


def _shown(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return value or '""'
    return str(value)


def _rows(cls: type, prefix: str) -> list[tuple[str, str, str]]:
    comments = _field_comments(cls)
    rows: list[tuple[str, str, str]] = []
    for field in dataclasses.fields(cls):
        value = _default(field)
        key = f"{prefix}{field.name}"
        if dataclasses.is_dataclass(value):
            rows.extend(_rows(type(value), f"{key}."))
        else:
            rows.append((key, _shown(value), comments.get(field.name, "")))
    return rows


PIPE_IN_A_CELL = "\\|"  # a literal | inside a markdown table cell


def _table(rows: list[tuple[str, str, str]]) -> str:
    lines = ["| key | default | meaning |", "|---|---|---|"]
    for key, default, meaning in rows:
        escaped = meaning.replace("|", PIPE_IN_A_CELL)
        lines.append(f"| `{key}` | `{default}` | {escaped} |")
    return "\n".join(lines)


def render() -> str:
    """The whole reference: training keys (``train.py``), then evaluation keys (``eval.py``)."""
    return "\n".join(
        [
            HEADER,
            "## `train.py`",
            "",
            _table(_rows(config.TrainConfig, "")),
            "",
            "## `eval.py`",
            "",
            _table(_rows(config.EvalConfig, "")),
            "",
        ]
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m walker_rl.config_reference")
    parser.add_argument("--check", action="store_true", help="exit 1 if the file is stale")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        if not DOC.is_file() or DOC.read_text() != text:
            print(f"{DOC} is out of date: run python -m walker_rl.config_reference")
            return 1
        return 0
    DOC.write_text(text)
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
