"""Replays the choice of ``best.pt`` over a run's candidates with other round sizes.

    python scripts/selection_replay.py RUN_DIR [--episodes 10 20 30] [--eval-episodes 100]
    python scripts/selection_replay.py RUN_DIR --score-all [--eval-episodes 50]
    python scripts/selection_replay.py --quick   # smoke test on a tiny run, in about a minute

RUN_DIR must have been trained with ``checkpoint.keep_candidates=true``: then
``checkpoints/candidates/episode_<n>.pt`` holds the run at every actor a scoring round played.
For each round size a fresh ``BestActorSelector`` (``walker_rl.selection``, the rule
``train.py`` uses) is handed the candidates in the order training handed them; the actor it
ends with is the one ``best.pt`` would hold. Training is not replayed: where the learning-rate
cap follows the first walking round (``schedule.walking_lr``), a round of another size would
bring it at another episode and the run would go on differently from there. With the run's
own round size the replay must make the run's choices, which the script checks against
``evaluations.csv`` first. Each final actor is then scored on ``--eval-episodes`` noise-free
episodes from env seed 1000 (``eval.py``'s).

``--score-all`` scores every candidate that way instead, to show which of them a rule could
have chosen: the actor of each scoring round, whether the run kept it, and its falls.
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
from pathlib import Path

import torch

from walker_rl.bench import SMOKE_TEST
from walker_rl.checkpoint import load_checkpoint
from walker_rl.evaluation import actor_from_checkpoint, run_episodes
from walker_rl.run_files import RunFiles
from walker_rl.selection import BestActorSelector

EVAL_SEED = 1000  # eval.py's first env seed


def read_rounds(run_dir: Path) -> list[dict]:
    with open(run_dir / "evaluations.csv", newline="") as file:
        return list(csv.DictReader(file))


def replay(run_dir: Path, rounds: list[dict], terrain: str, episodes: int) -> tuple[int, list]:
    """The training episode whose actor a selector of ``episodes`` per round ends with, and
    whether it kept each candidate."""
    with tempfile.TemporaryDirectory() as scratch:
        selector = BestActorSelector(terrain, episodes, Path(scratch) / "evaluations.csv")
        kept, chosen = [], None
        for row in rounds:
            episode = int(row["episode"])
            state = load_checkpoint(RunFiles(run_dir).candidate(episode))
            keep = selector.keep(
                actor_from_checkpoint(state), episode, int(row["frames"]), float(row["avg10"])
            )
            kept.append(keep)
            chosen = episode if keep else chosen
        selector.close()
    return chosen, kept


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run_dir", type=Path, nargs="?")
    parser.add_argument("--episodes", type=int, nargs="+", default=[10, 20, 30])
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument(
        "--score-all", action="store_true", help="score every candidate, not only the choices"
    )
    parser.add_argument("--quick", action="store_true", help="a smoke test on a tiny run")
    args = parser.parse_args()
    torch.set_num_threads(1)
    scratch = run_dir_or_tiny_run(parser, args)  # noqa: F841 (the tiny run lives until the end)
    if args.quick:
        args.episodes, args.eval_episodes = [2, 3], 2
    config = load_checkpoint(RunFiles(args.run_dir).last)["config"]
    terrain, own = config["env"]["terrain"], config["checkpoint"]["best_eval_episodes"]
    rounds = read_rounds(args.run_dir)
    _, kept = replay(args.run_dir, rounds, terrain, own)
    if kept != [row["kept"] == "1" for row in rounds]:
        sys.exit(
            f"error: replayed with {own} episodes per round, the choices differ from "
            f"{args.run_dir / 'evaluations.csv'}"
        )
    print(
        f"{args.run_dir}: {len(rounds)} candidates; its own {own} episodes per round replayed "
        "its choices"
    )
    seeds = range(EVAL_SEED, EVAL_SEED + args.eval_episodes)
    if args.score_all:
        score_all(args.run_dir, rounds, terrain, seeds)
    else:
        compare_round_sizes(args.run_dir, rounds, terrain, args.episodes, seeds)
    if args.quick:
        print(SMOKE_TEST)


def run_dir_or_tiny_run(
    parser: argparse.ArgumentParser, args: argparse.Namespace
) -> tempfile.TemporaryDirectory | None:
    """Sets ``args.run_dir`` to the run a script reads: with ``--quick`` (after the smoke-test
    banner) a fresh tiny run in a scratch directory, which it returns for the caller to keep
    until the end; else ``RUN_DIR``, required (and None is returned). Either way the run must
    have kept its candidates."""
    scratch = None
    if args.quick:
        print(SMOKE_TEST)
        scratch = tempfile.TemporaryDirectory()
        args.run_dir = tiny_run(Path(scratch.name))
    elif args.run_dir is None:
        parser.error("RUN_DIR is required (or --quick)")
    require_candidates(args.run_dir)
    return scratch


def require_candidates(run_dir: Path) -> None:
    """Exits with a one-line error unless ``run_dir`` kept its candidates."""
    if not RunFiles(run_dir).candidate(0).parent.is_dir():
        sys.exit(
            f"error: {run_dir}: no checkpoints/candidates/ (train it with "
            "checkpoint.keep_candidates=true)"
        )


def candidate_scores(run_dir: Path, episode: int, terrain: str, seeds: range) -> dict:
    """The candidate of ``episode`` on ``seeds``: its mean and min return, falls, episodes."""
    state = load_checkpoint(RunFiles(run_dir).candidate(episode))
    results, _ = run_episodes(actor_from_checkpoint(state), terrain, seeds)
    returns = [r.episode_return for r in results]
    return {
        "mean": sum(returns) / len(returns),
        "min": min(returns),
        "falls": sum(r.fell for r in results),
        "episodes": len(results),
    }


def scored(run_dir: Path, episode: int, terrain: str, seeds: range) -> str:
    """Table cells of the candidate of ``episode`` on ``seeds``: mean, min and falls."""
    score = candidate_scores(run_dir, episode, terrain, seeds)
    return f"{score['mean']:.1f} | {score['min']:.1f} | {score['falls']} of {score['episodes']}"


def compare_round_sizes(
    run_dir: Path, rounds: list[dict], terrain: str, sizes: list[int], seeds: range
) -> None:
    print(
        "| episodes per round | best.pt from episode | kept | eval mean | eval min | eval falls |"
    )
    print("|---|---|---|---|---|---|")
    for episodes in sizes:
        chosen, kept = replay(run_dir, rounds, terrain, episodes)
        cells = scored(run_dir, chosen, terrain, seeds)
        print(f"| {episodes} | {chosen} | {sum(kept)} of {len(kept)} | {cells} |")


def score_all(run_dir: Path, rounds: list[dict], terrain: str, seeds: range) -> None:
    print(
        "| candidate of episode | its round: worst, falls | kept | eval mean | eval min "
        "| eval falls |"
    )
    print("|---|---|---|---|---|---|")
    for row in rounds:
        episode = int(row["episode"])
        round_cells = f"{float(row['score']):.1f}, {row['falls']} of {row['played']}"
        kept = "yes" if row["kept"] == "1" else "no"
        print(
            f"| {episode} | {round_cells} | {kept} | {scored(run_dir, episode, terrain, seeds)} |"
        )


def tiny_run(root: Path) -> Path:
    """A few hundred frames of ``python train.py`` with every candidate kept."""
    from walker_rl.compose import compose_train_config
    from walker_rl.training import train

    cfg = compose_train_config(
        [
            "agent.hidden_sizes=[32,32]",
            "agent.learning_starts=50",
            "total_frames=600",
            "frames_per_batch=1",
            "progress=false",
            "compile=false",
            "logger=none",
            "seed=6",  # a new best average in each of its first four episodes
            "schedule.walking_lr=null",
            "checkpoint.best_eval_episodes=2",
            "checkpoint.keep_candidates=true",
        ]
    )
    train(cfg, root)
    return root


if __name__ == "__main__":
    main()
