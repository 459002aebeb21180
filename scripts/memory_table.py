"""Process memory beyond the replay buffer over a run, from its own ``episodes.csv``.

    python scripts/memory_table.py RUN_DIR [--every 20000]

Prints a markdown table with one row about every ``--every`` frames (and the last episode):
resident memory (``rss_mb``), the raw size of the stored transitions (``buffer_mb``), their
difference, which stays flat when nothing but the buffer grows, and the batch size in force
(a larger batch needs larger temporary tensors, which the allocator keeps).
"""

from __future__ import annotations

import argparse

from walker_rl.run_log import read_episodes


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run_dir")
    parser.add_argument("--every", type=int, default=20_000, help="frames between rows")
    args = parser.parse_args()
    rows = read_episodes(f"{args.run_dir}/episodes.csv")
    picked, next_frames = [], 0
    for row in rows:
        if row["frames"] >= next_frames:
            picked.append(row)
            next_frames = row["frames"] + args.every
    if picked[-1] is not rows[-1]:
        picked.append(rows[-1])
    print("| episode | frames | RSS MB | buffer MB | RSS - buffer MB | batch size |")
    print("|---|---|---|---|---|---|")
    for row in picked:
        beyond = row["rss_mb"] - row["buffer_mb"]
        print(
            f"| {int(row['episode'])} | {int(row['frames'])} | {row['rss_mb']:.0f} "
            f"| {row['buffer_mb']:.1f} | {beyond:.0f} | {int(row['batch_size'])} |"
        )
    later = [r["rss_mb"] - r["buffer_mb"] for r in rows if r["frames"] >= 20_000]
    if later:
        low, high = min(later), max(later)
        print(f"\nbeyond the buffer from 20k frames on: min {low:.0f} MB, max {high:.0f} MB")


if __name__ == "__main__":
    main()
