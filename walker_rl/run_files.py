"""Where a run directory keeps its checkpoints: ``checkpoints/last.pt``, ``best.pt``, the replay
buffer dump and the kept candidates (the README's "Outputs" has the whole layout)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class RunFiles:
    """The checkpoint paths of the run in ``run_dir``.

    Examples:
        >>> RunFiles(Path("outputs/run")).last.as_posix()
        'outputs/run/checkpoints/last.pt'
        >>> RunFiles(Path("outputs/run")).candidate(42).as_posix()
        'outputs/run/checkpoints/candidates/episode_42.pt'
    """

    run_dir: Path

    @property
    def checkpoints(self) -> Path:
        return Path(self.run_dir) / "checkpoints"

    @property
    def last(self) -> Path:
        """What a resume continues from, written every ``checkpoint.every_episodes``."""
        return self.checkpoints / "last.pt"

    @property
    def best(self) -> Path:
        """The run at the best actor it has checked; what ``eval.py checkpoint=RUN`` plays."""
        return self.checkpoints / "best.pt"

    @property
    def buffer(self) -> Path:
        """The replay buffer dump (``checkpoint.save_buffer``)."""
        return self.checkpoints / "buffer"

    def candidate(self, episode: int) -> Path:
        """Where ``checkpoint.keep_candidates`` writes the run at the actor of ``episode``."""
        return self.checkpoints / "candidates" / f"episode_{episode}.pt"
