"""A markdown table across runs: ``python -m walker_rl.report RUN_DIR_OR_FOLDER ...``.

One row per run (from its ``summary.json``), with episodes, frames and wall time until the
10-episode average first reached 300 ("not reached by episode N" otherwise), then the median
over the runs that reached it.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path

from walker_rl.plot import find_runs


def run_rows(runs: Sequence[Path]) -> list[dict]:
    rows = []
    for run in runs:
        summary = json.loads((run / "summary.json").read_text())
        rows.append({"run": str(run), **summary})
    return rows


def markdown_table(rows: Sequence[dict]) -> str:
    lines = [
        "| run | episodes to avg10 >= 300 | frames to 300 | wall time to 300 | best avg10 "
        "| episodes run | status |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        reached = row["first_episode_avg10_300"]
        best = row["best_avg10"]
        lines.append(
            f"| {row['run']} "
            f"| {reached if reached else 'not reached by episode ' + str(row['episodes'])} "
            f"| {row['frames_to_avg10_300'] or '-'} "
            f"| {_minutes(row['seconds_to_avg10_300'])} "
            f"| {'-' if best is None else f'{best:.1f}'} | {row['episodes']} | {row['status']} |"
        )
    reached = [r for r in rows if r["first_episode_avg10_300"]]
    if reached:
        lines.append(
            f"| **median of {len(reached)} of {len(rows)} that reached 300** "
            f"| {statistics.median(r['first_episode_avg10_300'] for r in reached):g} "
            f"| {statistics.median(r['frames_to_avg10_300'] for r in reached):g} "
            f"| {_minutes(statistics.median(r['seconds_to_avg10_300'] for r in reached))} "
            "| | | |"
        )
    return "\n".join(lines)


def _minutes(seconds: float | None) -> str:
    return "-" if seconds is None else f"{seconds / 60:.1f} min"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m walker_rl.report",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("paths", nargs="+", help="run directories or folders of runs")
    args = parser.parse_args(argv)
    try:
        runs = find_runs(args.paths)
    except FileNotFoundError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(markdown_table(run_rows(runs)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
