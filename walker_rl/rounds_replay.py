"""Would the median bar have chosen another ``best.pt`` in rounds scored by the older rule?

``python -m walker_rl.rounds_replay RUN_DIR ...``

Runs scored before the bar was the median of the incumbent's worst returns held each candidate
to the incumbent's worst return in that round alone (``walker_rl.selection`` explains both).
Their ``evaluations.csv`` still holds both actors' worst returns, so the median bar's
decisions can be worked out from the log for as long as it decides like the log did: once it
keeps another actor, the log has no returns of that actor as the incumbent. A candidate that
the old rule stopped early stopped at a return no higher than the incumbent's worst; the
median bar refuses it too when that return is no higher than the median, and otherwise the
log cannot tell, since the candidate's other episodes were not played.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from walker_rl.selection import incumbent_bar


@dataclass(frozen=True)
class Replay:
    """What the median bar makes of a run's logged rounds.

    ``outcome`` is ``"same"`` (every round decided as logged, so the same ``best.pt``),
    ``"differs"`` (round ``at_round`` decided otherwise) or ``"unknown"`` (the log cannot tell
    how round ``at_round`` would have gone).
    """

    rounds: int
    outcome: str
    at_round: int | None = None


def replay_rounds(rows: Sequence[dict[str, str]]) -> Replay:
    """Replays ``evaluations.csv`` rows (old columns: no ``bar``) under the median bar.

    Examples:
        >>> rows = [
        ...     {"score": "-90", "played": "3", "incumbent_score": "", "kept": "1"},
        ...     {"score": "300", "played": "3", "incumbent_score": "-95", "kept": "1"},
        ...     {"score": "250", "played": "1", "incumbent_score": "280", "kept": "0"},
        ... ]
        >>> replay_rounds(rows)
        Replay(rounds=3, outcome='same', at_round=None)
    """
    round_size = max(int(row["played"]) for row in rows)
    worst: list[float] = []  # the incumbent's worst return in each round it played
    for index, row in enumerate(rows):
        score = float(row["score"])
        if row["incumbent_score"] == "":  # no best.pt yet: every rule keeps the candidate
            worst = [score]
            continue
        worst.append(float(row["incumbent_score"]))
        bar = incumbent_bar(worst)
        if int(row["played"]) < round_size and score > bar:
            return Replay(len(rows), "unknown", index)
        kept = int(row["played"]) == round_size and score > bar
        if kept != (row["kept"] == "1"):
            return Replay(len(rows), "differs", index)
        if kept:
            worst = [score]
    return Replay(len(rows), "same")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run directories with evaluations.csv")
    args = parser.parse_args(argv)
    missing = [run for run in args.runs if not (run / "evaluations.csv").is_file()]
    if missing:
        print(f"error: no evaluations.csv in {', '.join(map(str, missing))}", file=sys.stderr)
        return 2
    for run in args.runs:
        with open(run / "evaluations.csv", newline="") as file:
            rows = list(csv.DictReader(file))
        if "bar" in rows[0]:
            print(f"{run}: scored with the median bar already")
            continue
        replay = replay_rounds(rows)
        if replay.outcome == "same":
            print(f"{run}: the same decision in all {replay.rounds} rounds, so the same best.pt")
        elif replay.outcome == "differs":
            print(f"{run}: round {replay.at_round} of {replay.rounds} would be decided otherwise")
        else:
            print(f"{run}: the log cannot tell round {replay.at_round} of {replay.rounds}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
