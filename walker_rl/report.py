"""A markdown table across runs: ``python -m walker_rl.report RUN_DIR_OR_FOLDER ...``.

One row per run (from its ``summary.json``), with episodes, frames and wall time until the
10-episode average first reached 300 ("not reached by episode N" otherwise), then the median
over the runs that reached it. With ``--compare``, one row per folder of runs (a variant's
seeds): medians, interquartile means with a bootstrap 95% interval, and the best.pt scores
that ``eval.py`` wrote into each run's ``eval/eval.json``. With ``--long``, one row per run on
what came after its first 10-episode average of 300: falls, 100-episode averages and the
episode at which Gym's "solved" (a 100-episode average >= 300) first held. With
``--every N``, runs side by side episode for episode: one row per N episodes, with each
run's mean return, falls and 10-episode average at the window's end. With ``--every-frames
N``, runs side by side at equal env steps (for runs whose episodes differ in length, as on
hardcore): one row per N frames while every run has played them, with each run's episode,
100-episode average and best clipped return so far, and the episode at which its schedules
were triggered.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from walker_rl.run_log import SOLVED_RETURN, SOLVED_WINDOW, find_runs, read_episodes


def run_rows(runs: Sequence[Path]) -> list[dict]:
    rows = []
    for run in runs:
        rows.append({"run": str(run), **_summary_of(run)})
    return rows


def summarised(runs: Sequence[Path]) -> list[Path]:
    """The runs that have a ``summary.json`` (written when a run's first episode ends); each
    one left out is named on stderr. Raises FileNotFoundError when none is left."""
    kept = [run for run in runs if (run / "summary.json").is_file()]
    for run in runs:
        if run not in kept:
            print(f"skipped {run}: no summary.json yet (first episode not ended)", file=sys.stderr)
    if not kept:
        raise FileNotFoundError(f"no run with a summary.json among {', '.join(map(str, runs))}")
    return kept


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


def interquartile_mean(values: Sequence[float]) -> float:
    """Mean of the middle half (rliable's IQM): drops the lowest and highest 25%, weighting
    the boundary items by the fraction of them that falls inside.

    Examples:
        >>> interquartile_mean([1, 2, 3, 4])
        2.5
        >>> interquartile_mean([0, 10, 10, 10, 10, 10, 10, 1000])
        10.0
    """
    ordered = sorted(float(v) for v in values)
    n = len(ordered)
    low, high = 0.25 * n, 0.75 * n
    total = weight = 0.0
    for i, value in enumerate(ordered):
        inside = max(0.0, min(i + 1, high) - max(i, low))
        total += inside * value
        weight += inside
    return total / weight


def bootstrap_interval(
    values: Sequence[float],
    statistic: Callable[[Sequence[float]], float] = interquartile_mean,
    resamples: int = 5000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` over the runs (resampled with
    replacement, fixed seed so that a table reprints the same)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    data = np.asarray(values, dtype=float)
    stats = [statistic(rng.choice(data, size=data.size)) for _ in range(resamples)]
    tail = (1 - confidence) / 2 * 100
    return float(np.percentile(stats, tail)), float(np.percentile(stats, 100 - tail))


def _summary_of(run: Path) -> dict:
    path = run / "summary.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def _eval_of(run: Path) -> dict | None:
    path = run / "eval" / "eval.json"
    return json.loads(path.read_text()) if path.is_file() else None


def variant_table(variants: dict[str, Sequence[Path]], cap: int) -> str:
    """One row per variant (label -> its runs): seeds at 300, episodes, frames and minutes
    to a 10-episode average of 300 (median, IQM and its bootstrap 95% interval; a run that
    did not reach 300 counts as ``cap`` episodes, and its frames and minutes as its last;
    one stopped before the cap is counted so too, and flagged),
    and the ``eval.py`` scores of the runs' best.pt (mean of means, worst run, falls)."""
    lines = [
        "| variant | reached 300 | episodes: median, IQM [95% CI] | frames: median, IQM "
        "| minutes: median | best.pt eval: mean (worst run) | falls / episodes |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, runs in variants.items():
        rows = run_rows(runs)
        reached = [r for r in rows if r["first_episode_avg10_300"]]
        short = sum(
            1 for r in rows if not r["first_episode_avg10_300"] and r["episodes"] < cap
        )  # stopped (or still running) before the cap without reaching 300
        episodes = [r["first_episode_avg10_300"] or cap for r in rows]
        frames = [r["frames_to_avg10_300"] or r["frames"] for r in rows]
        seconds = [r["seconds_to_avg10_300"] or r["wall_time"] for r in rows]
        low, high = bootstrap_interval(episodes)
        evals = [e for e in map(_eval_of, runs) if e is not None]
        if evals:
            means = [e["mean_return"] for e in evals]
            falls = sum(round(e["fraction_fell"] * e["episodes"]) for e in evals)
            played = sum(e["episodes"] for e in evals)
            scored = f"{statistics.mean(means):.1f} ({min(means):.1f})"
            fell = f"{falls} / {played}"
        else:
            scored = fell = "-"
        lines.append(
            f"| {label} | {len(reached)} of {len(rows)}"
            f"{f' ({short} stopped before the cap)' if short else ''} "
            f"| {statistics.median(episodes):g}, {interquartile_mean(episodes):.1f} "
            f"[{low:.1f}, {high:.1f}] "
            f"| {statistics.median(frames):g}, {interquartile_mean(frames):.0f} "
            f"| {statistics.median(seconds) / 60:.1f} | {scored} | {fell} |"
        )
    return "\n".join(lines)


def long_run_table(runs: Sequence[Path], at: Sequence[int] = (150, 200, 250)) -> str:
    """One row per run: its first 10-episode average of 300, the falls in the episodes after
    it, the 100-episode average at each episode of ``at`` it reached and at its last, and the
    first episode whose 100-episode average is >= 300 (Gym's "solved")."""
    lines = [
        "| run | avg10 >= 300 at | falls after it | "
        + " | ".join(f"avg100 at {e}" for e in at)
        + " | avg100 at the last | solved at | episodes run |",
        "|---|---|---|" + "---|" * len(at) + "---|---|---|",
    ]
    for run in runs:
        rows = read_episodes(run / "episodes.csv")
        first = next((int(r["episode"]) for r in rows if r["avg10"] >= SOLVED_RETURN), None)
        after = [r for r in rows if first is not None and r["episode"] > first]
        falls = f"{sum(int(r['fell']) for r in after)} of {len(after)}" if first else "-"
        by_episode = {int(r["episode"]): r["avg100"] for r in rows}
        averages = [f"{by_episode[e]:.1f}" if e in by_episode else "-" for e in at]
        full_windows = [r for r in rows if r["episode"] >= SOLVED_WINDOW]
        solved = next(
            (int(r["episode"]) for r in full_windows if r["avg100"] >= SOLVED_RETURN), None
        )
        last = f"{rows[-1]['avg100']:.1f}" if rows else "-"
        lines.append(
            f"| {run} | {first or '-'} | {falls} | " + " | ".join(averages) + f" | {last} "
            f"| {solved or 'not by ' + str(len(rows))} | {len(rows)} |"
        )
    return "\n".join(lines)


def window_table(runs: Sequence[Path], every: int = 100) -> str:
    """Runs side by side, one row per ``every`` episodes: each run's mean raw return over
    the window, its falls in it, and its 10-episode average at the window's last episode
    (``-`` where a run has not reached the window; ``(to E)`` where it stopped inside it at
    episode E)."""
    logs = {run: read_episodes(run / "episodes.csv") for run in runs}
    longest = max((len(rows) for rows in logs.values()), default=0)
    header = " | ".join(f"{run}: mean, falls, avg10 at the end" for run in runs)
    lines = [f"| episodes | {header} |", "|---|" + "---|" * len(runs)]
    for start in range(1, longest + 1, every):
        end = start + every - 1
        cells = []
        for rows in logs.values():
            window = [r for r in rows if start <= r["episode"] <= end]
            if not window:
                cells.append("-")
                continue
            mean = statistics.mean(r["return"] for r in window)
            falls = sum(int(r["fell"]) for r in window)
            last = int(window[-1]["episode"])
            partial = "" if last == end else f" (to {last})"
            cells.append(f"{mean:.1f}, {falls}, {window[-1]['avg10']:.1f}{partial}")
        lines.append(f"| {start}-{end} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def frames_table(runs: Sequence[Path], every: int = 20_000) -> str:
    """Runs side by side at equal env steps, one row per ``every`` frames for as long as
    every run has played them: each run's last episode ended by then, its 100-episode
    average there, its best clipped return so far and the episode that triggered its
    schedules (``summary.json``'s ``trigger_episode``; ``-`` if not yet)."""
    logs = {run: read_episodes(run / "episodes.csv") for run in runs}
    triggers = {run: _summary_of(run).get("trigger_episode") for run in runs}
    most = min((rows[-1]["frames"] if rows else 0 for rows in logs.values()), default=0)
    header = " | ".join(f"{run}: episode, avg100, best clipped return, trigger" for run in runs)
    lines = [f"| frames | {header} |", "|---|" + "---|" * len(runs)]
    for frames in range(every, int(most) + 1, every):
        cells = []
        for run, rows in logs.items():
            played = [r for r in rows if r["frames"] <= frames]
            if not played:
                cells.append("-")
                continue
            last = played[-1]
            triggered = triggers[run] is not None and triggers[run] <= last["episode"]
            trigger = triggers[run] if triggered else "-"
            best = max(r["clipped_return"] for r in played)
            cells.append(f"{int(last['episode'])}, {last['avg100']:.1f}, {best:.1f}, {trigger}")
        lines.append(f"| {frames:,} | " + " | ".join(cells) + " |")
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
    table = parser.add_mutually_exclusive_group()
    table.add_argument(
        "--compare",
        action="store_true",
        help="one row per folder (a variant's seeds) instead of one per run",
    )
    table.add_argument(
        "--long",
        action="store_true",
        help="one row per run on what came after its first 300: falls, avg100, solved",
    )
    table.add_argument(
        "--every",
        type=int,
        metavar="N",
        help="runs side by side, one row per N episodes: mean return, falls, avg10",
    )
    table.add_argument(
        "--every-frames",
        type=int,
        metavar="N",
        help="runs side by side, one row per N frames: episode, avg100, best clipped "
        "return, trigger",
    )
    parser.add_argument(
        "--label",
        action="append",
        help="with --compare: one label per path; paths with the same label are one variant",
    )
    parser.add_argument(
        "--cap",
        type=int,
        default=200,
        help="with --compare: episodes counted for a run that did not reach 300 (default 200)",
    )
    args = parser.parse_args(argv)
    for flag, value in (("--every", args.every), ("--every-frames", args.every_frames)):
        if value is not None and value < 1:
            parser.error(f"{flag} {value}: must be an integer >= 1")
    if args.label and (not args.compare or len(args.label) != len(args.paths)):
        parser.error(f"--label needs --compare and one label per path ({len(args.paths)})")
    try:
        if args.compare:
            variants: dict[str, list[Path]] = {}
            for i, path in enumerate(args.paths):
                label = args.label[i] if args.label else str(path)
                variants.setdefault(label, []).extend(summarised(find_runs([path])))
        else:
            runs = find_runs(args.paths)
            if not args.long and args.every is None and args.every_frames is None:
                runs = summarised(runs)
    except FileNotFoundError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.compare:
        print(variant_table(variants, args.cap))
    elif args.long:
        print(long_run_table(runs))
    elif args.every is not None:
        print(window_table(runs, args.every))
    elif args.every_frames is not None:
        print(frames_table(runs, args.every_frames))
    else:
        print(markdown_table(run_rows(runs)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
