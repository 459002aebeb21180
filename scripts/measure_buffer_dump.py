"""Time and disk of ``checkpoint.save_buffer=true``: dump and reload a full replay buffer.

    python scripts/measure_buffer_dump.py [--items 1000000] [--dir /tmp/walker-buffer]
    python scripts/measure_buffer_dump.py --quick   # smoke test: 10,000 items

Fills a buffer with transitions of BipedalWalker's shapes (the keys train.py stores), then
times ``dumps`` and ``loads`` as the training loop calls them and reports the size on disk.
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

import torch
from tensordict import TensorDict

from walker_rl.bench import SMOKE_TEST
from walker_rl.replay import make_replay_buffer


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--items", type=int, default=1_000_000, help="transitions stored")
    parser.add_argument(
        "--dir", default="/tmp/walker-buffer", help="where to dump (emptied, then removed)"
    )
    parser.add_argument(
        "--quick", action="store_true", help="a smoke test: 10,000 items; not a measurement"
    )
    args = parser.parse_args()
    if args.quick:
        args.items = 10_000
        print(SMOKE_TEST)
    if args.items < 1:
        parser.error(f"--items={args.items}: must be at least 1")
    n, path = args.items, Path(args.dir)
    shutil.rmtree(path, ignore_errors=True)
    buffer = make_replay_buffer(n, "fade")
    chunk = 100_000
    for start in range(0, n, chunk):
        size = min(chunk, n - start)
        buffer.extend(
            TensorDict(
                {
                    "observation": torch.randn(size, 24),
                    "action": torch.rand(size, 4),
                    "next": {
                        "observation": torch.randn(size, 24),
                        "reward": torch.randn(size, 1),
                        "done": torch.zeros(size, 1, dtype=torch.bool),
                        "terminated": torch.zeros(size, 1, dtype=torch.bool),
                    },
                },
                batch_size=[size],
            )
        )
    t0 = time.perf_counter()
    buffer.dumps(path)
    dump_s = time.perf_counter() - t0
    disk = sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
    fresh = make_replay_buffer(n, "fade")
    t0 = time.perf_counter()
    fresh.loads(path)
    load_s = time.perf_counter() - t0
    assert len(fresh) == n
    print(f"items={n} dump_s={dump_s:.2f} load_s={load_s:.2f} disk_MB={disk / 1e6:.0f}")
    shutil.rmtree(path, ignore_errors=True)
    if args.quick:
        print(SMOKE_TEST)


if __name__ == "__main__":
    main()
