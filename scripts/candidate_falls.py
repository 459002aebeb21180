"""Who falls after a run first walks: the online actor with and without noise, or the average.

    python scripts/candidate_falls.py RUN_DIR --first 36 --last 104 [--episodes 10]
    python scripts/candidate_falls.py --quick   # smoke test on a tiny run, in seconds

RUN_DIR must have been trained with ``checkpoint.keep_candidates=true``. Each kept candidate
file whose episode lies in ``--first``..``--last`` holds both the online actor (the agent's
state, which the collector acts with) and, with ``agent.candidate_average_frames``, the moving
average of its weights that ``best.pt``'s selector scored (``scored_actor``). Each candidate
plays the same ``--episodes`` episodes from env seed 1000 (``eval.py``'s) three ways: the
online actor without noise, the collector's policy (the online actor with the exploration
noise of the checkpoint's ``sigma_a``; with ``agent.acting_average_frames``, the acting
average with that noise), and the scored actor without noise. The table gives each one's
falls and mean return per candidate, and the totals. The noise is one stream seeded at 0 and
drawn candidate after candidate, so the same command gives the same table.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from checkpoint_replay import agent_from_checkpoint
from selection_replay import EVAL_SEED, read_rounds, run_dir_or_tiny_run

from walker_rl.bench import SMOKE_TEST
from walker_rl.checkpoint import load_checkpoint
from walker_rl.evaluation import EpisodeResult, actor_from_checkpoint, run_episodes
from walker_rl.run_files import RunFiles

PLAYERS = ("online actor", "online actor + noise", "scored actor")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run_dir", type=Path, nargs="?")
    parser.add_argument("--first", type=int, default=0, help="first training episode")
    parser.add_argument("--last", type=int, default=10**9, help="last training episode")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--quick", action="store_true", help="a smoke test on a tiny run")
    args = parser.parse_args()
    torch.set_num_threads(1)
    scratch = run_dir_or_tiny_run(parser, args)  # noqa: F841 (the tiny run lives until the end)
    torch.manual_seed(0)  # one stream of exploration noise, drawn candidate after candidate
    if args.quick:
        args.episodes = 1
    episodes = [int(row["episode"]) for row in read_rounds(args.run_dir)]  # one file per round
    episodes = [e for e in episodes if args.first <= e <= args.last]
    if not episodes:
        parser.error(f"no kept candidate in episodes {args.first}..{args.last}")
    seeds = range(EVAL_SEED, EVAL_SEED + args.episodes)
    header = " | ".join(f"{player}: falls, mean" for player in PLAYERS)
    print(f"| candidate of episode | sigma_a | {header} |")
    print("|---|---|" + "---|" * len(PLAYERS))
    totals = {player: [] for player in PLAYERS}
    for episode in episodes:
        sigma, played = play_three_ways(RunFiles(args.run_dir).candidate(episode), seeds)
        cells = []
        for player, results in zip(PLAYERS, played, strict=True):
            totals[player] += results
            cells.append(cell(results))
        print(f"| {episode} | {sigma:.3f} | " + " | ".join(cells) + " |")
    print(f"| all {len(episodes)} | | " + " | ".join(cell(totals[p]) for p in PLAYERS) + " |")
    if args.quick:
        print(SMOKE_TEST)


def play_three_ways(path: Path, seeds: range) -> tuple[float, list[list[EpisodeResult]]]:
    """The checkpoint's ``sigma_a`` and the episodes of each of ``PLAYERS`` on ``seeds``."""
    state = load_checkpoint(path)
    agent, noisy_policy = agent_from_checkpoint(state)
    actors = (agent.actor, noisy_policy, actor_from_checkpoint(state))
    terrain = state["config"]["env"]["terrain"]
    return state["knobs"]["sigma_a"], [run_episodes(actor, terrain, seeds)[0] for actor in actors]


def cell(results: list[EpisodeResult]) -> str:
    """A table cell: falls out of the episodes played, and their mean return."""
    mean = sum(r.episode_return for r in results) / len(results)
    return f"{sum(r.fell for r in results)} of {len(results)}, {mean:.1f}"


if __name__ == "__main__":
    main()
