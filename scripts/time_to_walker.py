"""Wall time until ``best.pt`` held a walker: an actor scoring at least 290 over 20 episodes.

    python scripts/time_to_walker.py RUN_DIR [--episodes 20] [--target 290]
    python scripts/time_to_walker.py --quick   # smoke test on a tiny run, in seconds

RUN_DIR must have been trained with ``checkpoint.keep_candidates=true``. The actors that
became ``best.pt`` (``evaluations.csv``'s kept rows), from the first walking round on
(``summary.json``'s ``walking_episode``; without one, from the last ``best.pt``), are scored
in order on ``--episodes`` noise-free episodes from env seed 1000 (``eval.py``'s) until one
scores ``--target`` or more on average (``selection_replay.py`` scores them, and makes the
``--quick`` run). Each row gives the run's wall time at the end of the
training episode that made the candidate (``episodes.csv``), before its scoring round; the
last line names the first walker, and ``time_to_walker.json`` in RUN_DIR holds the rows.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import torch
from selection_replay import EVAL_SEED, candidate_scores, run_dir_or_tiny_run

from walker_rl.bench import SMOKE_TEST
from walker_rl.checkpoint import load_checkpoint
from walker_rl.run_files import RunFiles


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run_dir", type=Path, nargs="?")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--target", type=float, default=290.0)
    parser.add_argument("--quick", action="store_true", help="a smoke test on a tiny run")
    args = parser.parse_args()
    torch.set_num_threads(1)
    scratch = run_dir_or_tiny_run(parser, args)  # noqa: F841 (the tiny run lives until the end)
    if args.quick:
        args.episodes = 1
    walker_search(args.run_dir, args.episodes, args.target)
    if args.quick:
        print(SMOKE_TEST)


def walker_search(run_dir: Path, episodes: int, target: float) -> list[dict]:
    """Scores the kept candidates in order until one reaches ``target``; prints and saves."""
    summary = json.loads((run_dir / "summary.json").read_text())
    with open(run_dir / "episodes.csv", newline="") as file:
        minutes = {int(r["episode"]): float(r["wall_time"]) / 60 for r in csv.DictReader(file)}
    with open(run_dir / "evaluations.csv", newline="") as file:
        kept = [int(r["episode"]) for r in csv.DictReader(file) if r["kept"] == "1"]
    start = summary["walking_episode"] or summary["best_episode"]
    terrain = load_checkpoint(RunFiles(run_dir).last)["config"]["env"]["terrain"]
    seeds = range(EVAL_SEED, EVAL_SEED + episodes)
    print("| best.pt from episode | minutes | mean | min | falls |")
    print("|---|---|---|---|---|")
    rows: list[dict] = []
    for episode in (e for e in kept if e >= start):
        row = {
            "episode": episode,
            "minutes": minutes[episode],
            **candidate_scores(run_dir, episode, terrain, seeds),
        }
        rows.append(row)
        print(
            f"| {episode} | {row['minutes']:.1f} | {row['mean']:.1f} | {row['min']:.1f} "
            f"| {row['falls']} of {row['episodes']} |"
        )
        if row["mean"] >= target:
            break
    walker = rows[-1] if rows and rows[-1]["mean"] >= target else None
    (run_dir / "time_to_walker.json").write_text(
        json.dumps({"episodes": episodes, "target": target, "rows": rows, "walker": walker})
    )
    if walker is None:
        print(f"{run_dir}: no best.pt scored {target} or more")
    else:
        print(
            f"{run_dir}: first walker at episode {walker['episode']}, {walker['minutes']:.1f} min"
        )
    return rows


if __name__ == "__main__":
    main()
