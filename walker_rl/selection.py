"""Which actor ``best.pt`` keeps: the one that walked best without noise (policy checkpoints).

The 10-episode training average lags the weights: the episodes behind it were played with
noise by the actors of earlier updates, so a run can reach its best average just as its
latest updates break the actor (docs/results.md traces one). So at each new best training
average the actor is scored, TD7-style (Fujimoto et al. 2023): its score is the worst return
of ``episodes`` noise-free episodes on fixed seeds, scoring stops at the first episode that
cannot beat ``best.pt``'s score, and ``best.pt`` is replaced only by a higher score.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from tensordict.nn import TensorDictModule

from walker_rl.evaluation import run_episodes
from walker_rl.run_log import CsvLog

# Selection episodes start from seeds no training episode (seed + k) or eval.py default
# (1000 + i) uses in practice, so eval.py scores best.pt on episodes it was not chosen on.
SELECTION_SEED = 2_000_000

SELECTION_COLUMNS = (
    "episode",  # the training episode whose 10-episode average was a new best
    "frames",
    "avg10",
    "score",  # the worst raw return of the episodes played
    "mean_return",  # their mean
    "played",  # episodes played (fewer than asked when one could not beat best.pt)
    "seconds",  # wall time the scoring took
    "kept",  # 1 when this actor became best.pt
)


class BestActorSelector:
    """Scores the actor at each new best training average; says whether ``best.pt`` takes it.

    Args:
        terrain: the terrain to score on (the run's own).
        episodes: noise-free episodes per score (seeds ``SELECTION_SEED + i``); 0 keeps every
            new best training average unscored.
        log_path: ``evaluations.csv``, one row per score (only written when ``episodes > 0``).
        best_score: the best score of the run so far (from its checkpoint, on resume).

    Examples:
        >>> from walker_rl.networks import make_actor
        >>> selector = BestActorSelector("normal", episodes=0, log_path=Path("unused.csv"))
        >>> selector.keep(make_actor(24, 4, [8]), episode=1, frames=50, avg10=-100.0)
        True
    """

    def __init__(
        self, terrain: str, episodes: int, log_path: Path, best_score: float | None = None
    ) -> None:
        self.terrain = terrain
        self.episodes = episodes
        self.best_score = best_score
        self._log = CsvLog(log_path, SELECTION_COLUMNS) if episodes > 0 else None

    def score(self, actor: TensorDictModule) -> tuple[float, float, int]:
        """``(worst return, mean return, episodes played)``, stopping once it cannot win."""
        seeds = [SELECTION_SEED + i for i in range(self.episodes)]
        results, _ = run_episodes(actor, self.terrain, seeds, stop_at_or_below=self.best_score)
        returns = [r.episode_return for r in results]
        return min(returns), math.fsum(returns) / len(returns), len(returns)

    def keep(self, actor: TensorDictModule, episode: int, frames: int, avg10: float) -> bool:
        """Called at a new best training average: should ``best.pt`` now hold ``actor``?"""
        if self._log is None:
            return True
        start = time.perf_counter()
        score, mean_return, played = self.score(actor)
        seconds = time.perf_counter() - start
        kept = self.best_score is None or score > self.best_score
        if kept:
            self.best_score = score
        self._log.write(
            {
                "episode": episode,
                "frames": frames,
                "avg10": avg10,
                "score": score,
                "mean_return": mean_return,
                "played": played,
                "seconds": seconds,
                "kept": kept,
            }
        )
        return kept

    def close(self) -> None:
        if self._log is not None:
            self._log.close()
