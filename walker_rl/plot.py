"""Learning curves from runs' own ``episodes.csv``: ``python -m walker_rl.plot RUN_DIR ...``.

Each argument is a run directory (holding ``episodes.csv``) or a folder of them, such as a
Hydra multirun directory; runs are grouped by their parent folder name, or by ``--label``.
One run is drawn as its episode returns with the 10-episode average on top; several runs of a
group as the mean 10-episode average with a band from the lowest to the highest seed, over
the runs still going at each episode (a run that stopped at its target holds its last value).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from walker_rl.run_log import SOLVED_RETURN, find_runs, read_episodes


def _curves(run: Path) -> tuple[np.ndarray, np.ndarray]:
    rows = read_episodes(run / "episodes.csv")
    return np.array([r["return"] for r in rows]), np.array([r["avg10"] for r in rows])


def _reached_target(run: Path) -> bool:
    """Whether the run stopped because its 10-episode average reached ``target_avg10``."""
    summary, config = run / "summary.json", run / "config.yaml"
    if not summary.is_file() or not config.is_file():
        return False
    data = json.loads(summary.read_text())
    target = (yaml.safe_load(config.read_text()) or {}).get("target_avg10")
    best = data.get("best_avg10")
    finished = data.get("status") == "finished"
    return finished and target is not None and best is not None and best >= target


def plot_runs(groups: dict[str, list[Path]], output: str | Path, title: str | None = None) -> Path:
    """Draws ``groups`` (label -> run directories) into the PNG ``output``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=120)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for (label, runs), color in zip(groups.items(), colors * 10, strict=False):
        curves = [_curves(run) for run in runs]
        if len(runs) == 1:
            returns, avg10 = curves[0]
            episodes = np.arange(1, len(returns) + 1)
            ax.plot(episodes, returns, color=color, alpha=0.3, lw=0.8)
            ax.plot(episodes, avg10, color=color, lw=1.8, label=f"{label} (10-episode average)")
            continue
        length = max(len(avg10) for _, avg10 in curves)
        # a run that stopped at its target holds its last average; one cut short (a cap,
        # an interrupt) leaves the mean and band to the runs still going
        padded = np.array(
            [
                np.pad(a, (0, length - len(a)), mode="edge")
                if _reached_target(run)
                else np.pad(a, (0, length - len(a)), constant_values=np.nan)
                for run, (_, a) in zip(runs, curves, strict=True)
            ]
        )
        episodes = np.arange(1, length + 1)
        ax.fill_between(
            episodes, np.nanmin(padded, 0), np.nanmax(padded, 0), color=color, alpha=0.2
        )
        ax.plot(
            episodes,
            np.nanmean(padded, 0),
            color=color,
            lw=1.8,
            label=f"{label}: mean of {len(runs)} seeds (band: min-max)",
        )
    ax.axhline(SOLVED_RETURN, color="gray", ls="--", lw=0.8)
    ax.set_xlabel("episode")
    ax.set_ylabel("return")
    ax.set_title(title or "BipedalWalker-v3")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output)
    plt.close(fig)
    return output


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m walker_rl.plot",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("paths", nargs="+", help="run directories or folders of runs")
    parser.add_argument("-o", "--output", default="curves.png", help="PNG to write")
    parser.add_argument(
        "--label",
        action="append",
        help="one label per path (default: the runs' parent folder name)",
    )
    parser.add_argument("--title", default=None)
    args = parser.parse_args(argv)
    if args.label and len(args.label) != len(args.paths):
        parser.error(f"--label given {len(args.label)} times for {len(args.paths)} paths")
    groups: dict[str, list[Path]] = {}
    try:
        for i, path in enumerate(args.paths):
            for run in find_runs([path]):
                label = args.label[i] if args.label else run.parent.name
                groups.setdefault(label, []).append(run)
    except FileNotFoundError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(plot_runs(groups, args.output, args.title))
    return 0


if __name__ == "__main__":
    sys.exit(main())
