"""The ATen operators of each whole-step graph, through TorchRL's losses and on plain tensors.

    python scripts/whole_step_ops.py          # every operator whose count differs
    python scripts/whole_step_ops.py --all    # every operator

``scripts/whole_step_update.py`` compiles each TD3 step (critic step; actor step with the
soft target update) as one graph, once through TorchRL's losses and replay buffer, once as
the same maths on plain tensors, and times them. This lists what those graphs are made of:
each step is traced by dynamo and AOTAutograd with inductor's decompositions, as inductor
receives it, and the graph's ATen operators are counted (the graphs then run eagerly; no
kernel is generated, so it takes seconds and its counts do not depend on the machine's
load). An operator that one side has and the other lacks, or has more of, is arithmetic,
copying or layout work that the other side does not pay for.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import torch
from torch._dynamo.backends.common import aot_autograd
from torch._functorch.aot_autograd import make_boxed_func
from torch._inductor.decomposition import select_decomp_table

from walker_rl.bench.measure import (
    BenchSettings,
    bench_agent,
    filled_buffer,
    plain_rows,
    plain_td3,
)

sys.path.insert(0, str(Path(__file__).parent))
import whole_step_update as whole  # noqa: E402

STEPS = ("critic step", "actor step")  # the order in which each variant's graphs compile


def counting_backend(graphs: list[Counter]) -> Callable:
    """A ``torch.compile`` backend that appends each graph's ATen operator counts to
    ``graphs`` (forward and backward alike) and runs the graph as traced."""

    def count(graph_module: torch.fx.GraphModule, example_inputs: list) -> Callable:
        counts = Counter(
            str(node.target).removeprefix("aten.").split(".")[0]
            for node in graph_module.graph.nodes
            if node.op == "call_function" and str(node.target).startswith("aten.")
        )
        graphs.append(counts)
        return make_boxed_func(graph_module.forward)

    return aot_autograd(fw_compiler=count, bw_compiler=count, decompositions=select_decomp_table())


def torchrl_graphs() -> list[Counter]:
    """Operator counts of ``WholeStepAgentUpdate``'s two graphs, on one sampled batch."""
    graphs: list[Counter] = []
    settings = BenchSettings()
    # compile_backend only sets the loss up as the compiled update has it (vmapped critics);
    # its own compiled losses never run here
    agent = bench_agent(settings, compile_backend="inductor")
    update = whole.WholeStepAgentUpdate(agent, backend=counting_backend(graphs))
    buffer = filled_buffer("uniform", settings.device)
    for _ in range(2):  # the second call runs the actor step too
        update(buffer.sample(settings.batch_size))
    return graphs


def plain_graphs() -> list[Counter]:
    """Operator counts of ``WholeStepPlainUpdate``'s two graphs."""
    graphs: list[Counter] = []
    settings = BenchSettings()
    update = whole.WholeStepPlainUpdate(plain_td3(settings), backend=counting_backend(graphs))
    rows = plain_rows(settings.batch_size, torch.Generator().manual_seed(0), settings.device)
    for _ in range(2):
        update(*rows)
    return graphs


def ops_table(torchrl: list[Counter], plain: list[Counter], every_op: bool) -> list[str]:
    """Markdown rows: each operator's count per step and side, then each side's total."""
    if len(torchrl) != len(STEPS) or len(plain) != len(STEPS):
        raise RuntimeError(
            f"expected {len(STEPS)} graphs a side, got {len(torchrl)} and {len(plain)}"
        )
    header = " | ".join(f"{step}: {side}" for step in STEPS for side in ("TorchRL", "plain"))
    lines = [f"| ATen operator | {header} |", "|---" * (2 * len(STEPS) + 1) + "|"]
    names = sorted(set().union(*torchrl, *plain))
    for name in names:
        cells = [graphs[i][name] for i in range(len(STEPS)) for graphs in (torchrl, plain)]
        if every_op or any(cells[i] != cells[i + 1] for i in range(0, len(cells), 2)):
            lines.append(f"| {name} | " + " | ".join(str(c) for c in cells) + " |")
    totals = [sum(graphs[i].values()) for i in range(len(STEPS)) for graphs in (torchrl, plain)]
    lines.append("| **all operators** | " + " | ".join(str(t) for t in totals) + " |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--all", action="store_true", help="list every operator, not only those that differ"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    print("\n".join(ops_table(torchrl_graphs(), plain_graphs(), args.all)))


if __name__ == "__main__":
    main()
