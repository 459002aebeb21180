"""Why inductor is slower than aot_eager for the TD3 update on a CPU: it writes masks slowly.

    python scripts/inductor_masks.py [--calls 300]

The backward of a ReLU needs to know where its output was zero. Inductor's partitioner keeps
that as a bool mask (1 byte per element instead of 4), and inductor's generated CPU code
writes bool and uint8 tensors far more slowly than float ones. This times, eagerly and
compiled, the mask ``x <= 0`` of a tensor shaped like the twin critics' first-layer output
(2 x 100 x 400), as bool, as uint8 and as float, beside the ReLU itself.
"""

from __future__ import annotations

import argparse
import time

import torch


def microseconds_per_call(fn, x: torch.Tensor, calls: int) -> float:
    for _ in range(10):
        fn(x)
    start = time.perf_counter()
    for _ in range(calls):
        fn(x)
    return (time.perf_counter() - start) / calls * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--calls", type=int, default=300)
    args = parser.parse_args()
    torch.set_num_threads(1)
    x = torch.randn(2, 100, 400)
    ops = {
        "x <= 0 (bool)": lambda x: x <= 0,
        "x <= 0 as uint8": lambda x: (x <= 0).to(torch.uint8),
        "x <= 0 as float": lambda x: (x <= 0).float(),
        "relu(x)": torch.relu,
    }
    print("| op | eager (us) | inductor (us) |\n|---|---|---|")
    for name, op in ops.items():
        eager = microseconds_per_call(op, x, args.calls)
        compiled = microseconds_per_call(torch.compile(op), x, args.calls)
        print(f"| `{name}` | {eager:.0f} | {compiled:.0f} |")


if __name__ == "__main__":
    main()
