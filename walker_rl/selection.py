"""Which actor ``best.pt`` keeps: the one that walked best without noise (policy checkpoints).

The 10-episode training average lags the weights: the episodes behind it were played with
noise by the actors of earlier updates, so a run can reach its best average just as its
latest updates break the actor (docs/results.md traces one). So at each new best training
average the actor is scored, TD7-style (Fujimoto et al. 2023), on ``episodes`` noise-free
episodes.

Each scoring is a round between the candidate and the actor ``best.pt`` holds (the incumbent),
on the same episodes, drawn anew for every round. Against a score kept from an earlier round
on fixed episodes, a fragile actor that happened to walk those few episodes would win and stay
(docs/results.md shows one that then fell in 10 of 20 evaluation episodes); in rounds it has to
walk fresh episodes again each time a new candidate comes.

The incumbent is held to what it showed over every round it has played: its bar is the median
of its worst returns in those rounds (this one included), so one unlucky round does not hand
``best.pt`` to a candidate that did no better. The worst return of the latest round alone let
one run swap an actor that had walked 60 episodes without a fall for one whose worst return
was -17.4 (docs/results.md).
"""

from __future__ import annotations

import copy
import math
import statistics
import time
from collections.abc import Sequence
from pathlib import Path

from tensordict.nn import TensorDictModule

from walker_rl.config import MAX_SELECTION_EPISODES
from walker_rl.evaluation import EpisodeResult, run_episodes
from walker_rl.run_log import CsvLog

# Selection episodes start from seeds no training episode (seed + k) or eval.py default
# (1000 + i) uses in practice, so eval.py scores best.pt on episodes it was not chosen on.
SELECTION_SEED = 2_000_000
SEEDS_PER_ROUND = MAX_SELECTION_EPISODES  # round r plays SELECTION_SEED + r * SEEDS_PER_ROUND + i

SELECTION_COLUMNS = (
    "episode",  # the training episode whose 10-episode average was a new best
    "frames",
    "avg10",
    "round",  # 0, 1, ...: which episodes were played (selection_seeds)
    "score",  # the candidate's worst raw return of the episodes it played
    "mean_return",  # their mean
    "played",  # episodes played (fewer than asked once the candidate could not win)
    "falls",  # the candidate's falls in the episodes it played
    "incumbent_score",  # best.pt's worst return on the same episodes (empty: no best.pt yet)
    "incumbent_mean_return",
    "incumbent_falls",
    "incumbent_rounds",  # rounds best.pt's actor has played, this one and the one it won included
    "bar",  # the median of its worst returns in them: the score the candidate has to beat
    "seconds",  # wall time the round took
    "kept",  # 1 when the candidate became best.pt
)


def selection_seeds(round_index: int, episodes: int) -> list[int]:
    """The env seeds of one scoring round: ``episodes`` of them, none shared with another."""
    if not 0 <= episodes <= SEEDS_PER_ROUND:
        raise ValueError(f"episodes={episodes}: must be between 0 and {SEEDS_PER_ROUND}")
    first = SELECTION_SEED + round_index * SEEDS_PER_ROUND
    return list(range(first, first + episodes))


def incumbent_bar(incumbent_worst: Sequence[float]) -> float:
    """The score a candidate has to beat: the median of the incumbent's worst return in each
    round it has played, the one it won and the current one included.

    Examples:
        >>> incumbent_bar([308.8, 309.4, -47.2])
        308.8
    """
    return statistics.median(incumbent_worst)


class BestActorSelector:
    """At each new best training average, plays the candidate against ``best.pt``'s actor.

    Both play the same ``episodes`` noise-free episodes (``selection_seeds(round, episodes)``,
    a fresh set every round). The incumbent plays them all; its bar is the median of its
    worst returns over every round it has played, this one and the one it won included. The
    candidate stops at the first episode that returns no more than the bar, since it can no
    longer win, and is kept when its worst return is above the bar.

    Args:
        terrain: the terrain to score on (the run's own).
        episodes: noise-free episodes per round; 0 keeps every new best training average
            unscored.
        log_path: ``evaluations.csv``, one row per round (only written when ``episodes > 0``).

    A resumed run restores the rounds played, the incumbent and its worst returns with
    ``load_state_dict``, so it plays the same episodes against the same actor.

    Examples:
        >>> from walker_rl.networks import make_actor
        >>> selector = BestActorSelector("normal", episodes=0, log_path=Path("unused.csv"))
        >>> selector.keep(make_actor(24, 4, [8]), episode=1, frames=50, avg10=-100.0)
        True
    """

    def __init__(self, terrain: str, episodes: int, log_path: Path) -> None:
        selection_seeds(0, episodes)  # checks episodes
        self.terrain = terrain
        self.episodes = episodes
        self.incumbent: TensorDictModule | None = None  # the actor best.pt holds
        self.incumbent_worst: list[float] = []  # its worst return in each round it played
        self.rounds = 0
        # the last kept candidate's score in the round it won (None until one is kept in
        # this process; a resumed run's earlier one is in its summary)
        self.best_score: float | None = None
        self._log = CsvLog(log_path, SELECTION_COLUMNS) if episodes > 0 else None

    def keep(self, actor: TensorDictModule, episode: int, frames: int, avg10: float) -> bool:
        """Called at a new best training average: should ``best.pt`` now hold ``actor``?"""
        if self._log is None:
            return True
        start = time.perf_counter()
        seeds = selection_seeds(self.rounds, self.episodes)
        row: dict = {"episode": episode, "frames": frames, "avg10": avg10, "round": self.rounds}
        bar = None
        if self.incumbent is not None:
            held, _ = run_episodes(self.incumbent, self.terrain, seeds)
            self.incumbent_worst.append(_worst(held))
            bar = incumbent_bar(self.incumbent_worst)
            row |= {
                "incumbent_score": self.incumbent_worst[-1],
                "incumbent_mean_return": _mean(held),
                "incumbent_falls": _falls(held),
                "incumbent_rounds": len(self.incumbent_worst),
                "bar": bar,
            }

        def keep_playing(results: list[EpisodeResult]) -> bool:
            return bar is None or _worst(results) > bar

        played, _ = run_episodes(actor, self.terrain, seeds, keep_playing=keep_playing)
        kept = keep_playing(played)  # False too when it stopped early
        score = _worst(played)
        if kept:
            self.best_score = score
            self.incumbent = copy.deepcopy(actor).requires_grad_(False)
            self.incumbent_worst = [score]
        row |= {
            "score": score,
            "mean_return": _mean(played),
            "played": len(played),
            "falls": _falls(played),
            "seconds": time.perf_counter() - start,
            "kept": kept,
        }
        self._log.write(row)
        self.rounds += 1
        return kept

    def state_dict(self) -> dict:
        """What a resume needs to play the same rounds: their count, the incumbent and its
        worst returns."""
        incumbent = None if self.incumbent is None else self.incumbent.state_dict()
        return {
            "rounds": self.rounds,
            "incumbent": incumbent,
            "incumbent_worst": list(self.incumbent_worst),
        }

    def load_state_dict(self, state: dict, like: TensorDictModule) -> None:
        """Restores ``state_dict()``; the incumbent is rebuilt as a copy of ``like``. A state
        written before the worst returns were kept starts them empty."""
        self.rounds = state["rounds"]
        self.incumbent = None
        self.incumbent_worst = [float(v) for v in state.get("incumbent_worst", [])]
        if state["incumbent"] is not None:
            self.incumbent = copy.deepcopy(like).requires_grad_(False)
            self.incumbent.load_state_dict(state["incumbent"])

    def close(self) -> None:
        if self._log is not None:
            self._log.close()


def _worst(results: list[EpisodeResult]) -> float:
    return min(r.episode_return for r in results)


def _falls(results: list[EpisodeResult]) -> int:
    return sum(r.fell for r in results)


def _mean(results: list[EpisodeResult]) -> float:
    return math.fsum(r.episode_return for r in results) / len(results)
