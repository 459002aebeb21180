"""``torch.compile`` of the TD3 losses, with an inductor graph pass for fast CPU backwards."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable

import torch
import torch._dynamo.config
import torch._inductor.config
from torch._inductor.custom_graph_pass import CustomGraphPass, get_hash_for_files
from torch.utils.checkpoint import CheckpointPolicy

aten = torch.ops.aten
_ALIASES = (aten.alias.default, aten.view.default)
_TRANSPOSE = [0, 2, 1]
# graphs kept per compiled loss (dynamo's default is 8): a batch-size schedule padded in steps
# of 32 from 100 to 512 needs 14
RECOMPILE_LIMIT = 64


class CpuBackwardPass(CustomGraphPass):
    """Inductor joint-graph pass: two rewrites that make the losses' CPU backwards cheaper.

    It runs on each forward + backward graph before inductor splits it in two (what each
    rewrite buys: docs/benchmarks.md).

    Args:
        recompute_relu_masks: mark every ReLU mask ``relu(x) <= 0`` for recompute in the
            backward. Otherwise the partitioner saves the mask as a bool tensor (1 byte per
            element rather than the float output's 4), and inductor's vectorised CPU code
            stores bool tensors far slower than float ones.
            This changes where values are computed, not what they are.
        gradients_in_parameter_layout: compute a batched weight gradient ``(A @ B)^T`` as
            ``B^T @ A^T``. Traced as written, the gradient of a vmapped linear layer's weight is
            the transpose of a contiguous product, so the autograd engine copies it into the
            weight's layout (about 0.5 ms per update for the critics' 300 x 400 weights);
            written the other way it is produced in that layout. The same products are summed,
            perhaps in another order, so results agree to float rounding.

    Examples:
        >>> import torch
        >>> from torch import nn
        >>> net = nn.Sequential(nn.Linear(3, 8), nn.ReLU(), nn.Linear(8, 1))
        >>> _ = net.requires_grad_(False)  # input gradients only, as in TD3's actor loss
        >>> x = torch.randn(4, 3, requires_grad=True)
        >>> with torch._inductor.config.patch(joint_custom_pre_pass=CpuBackwardPass()):
        ...     torch.compile(lambda x: net(x).sum())(x).backward()
        >>> x.grad.shape
        torch.Size([4, 3])
    """

    def __init__(
        self, recompute_relu_masks: bool = True, gradients_in_parameter_layout: bool = True
    ) -> None:
        self.recompute_relu_masks = recompute_relu_masks
        self.gradients_in_parameter_layout = gradients_in_parameter_layout

    def __call__(self, graph: torch.fx.Graph) -> None:
        for node in list(graph.nodes):
            if self.recompute_relu_masks and _is_relu_mask(node):
                node.meta["recompute"] = CheckpointPolicy.MUST_RECOMPUTE
            if self.gradients_in_parameter_layout:
                _swap_transposed_product(graph, node)

    def uuid(self) -> str:  # inductor's cache key: a cached graph is reused only if it matches
        flags = f"{self.recompute_relu_masks}-{self.gradients_in_parameter_layout}"
        return f"{get_hash_for_files((__file__,)).hex()}-{flags}"


def _is_relu_mask(node: torch.fx.Node) -> bool:
    if node.target is not aten.le.Scalar or node.args[1] != 0:
        return False
    source = node.args[0]
    while source.target in _ALIASES:  # vmap puts an alias after each ReLU
        source = source.args[0]
    return source.target is aten.relu.default


def _swap_transposed_product(graph: torch.fx.Graph, node: torch.fx.Node) -> None:
    """Rewrites ``permute(bmm(a, b), [0, 2, 1])`` (maybe through a view) as ``bmm(b^T, a^T)``."""
    if node.target is not aten.permute.default or list(node.args[1]) != _TRANSPOSE:
        return
    view = node.args[0]
    product = view.args[0] if view.target is aten.view.default else view
    if product.target is not aten.bmm.default or len(product.users) != 1 or len(view.users) != 1:
        return
    if view.meta["val"].shape != product.meta["val"].shape:  # a reshaping view: not a transpose
        return
    a, b = product.args
    with graph.inserting_before(node):
        b_t = graph.call_function(aten.permute.default, (b, _TRANSPOSE))
        a_t = graph.call_function(aten.permute.default, (a, _TRANSPOSE))
        swapped = graph.call_function(aten.bmm.default, (b_t, a_t))
    b_t.meta["val"] = b.meta["val"].permute(*_TRANSPOSE)
    a_t.meta["val"] = a.meta["val"].permute(*_TRANSPOSE)
    swapped.meta["val"] = torch.bmm(b_t.meta["val"], a_t.meta["val"])
    node.replace_all_uses_with(swapped)
    for dead in dict.fromkeys((node, view, product)):  # outputs first, each once
        graph.erase_node(dead)


# dynamo's guards that ``guards="tensors"`` keeps: each tensor's shape, dtype, device and
# requires_grad, inputs that do not alias, and the global state (grad mode, autocast, ...)
TENSOR_AND_STATE_GUARDS = frozenset(
    {
        "TENSOR_MATCH",
        "NO_TENSOR_ALIASING",
        "GLOBAL_STATE",
        "TORCH_FUNCTION_MODE_STACK",
        "DEFAULT_DEVICE",
        "SHAPE_ENV",
    }
)
GUARDS = ("tensors", "all")


def keep_tensor_and_state_guards(entries: list) -> list[bool]:
    """dynamo ``guard_filter_fn`` that keeps only ``TENSOR_AND_STATE_GUARDS``.

    It drops the guards on Python objects: which modules, tensordicts and functions a graph
    went through, their ids, types and plain attributes (``noise_clip``, ``gamma``, ...).
    Tracing TD3's losses through TorchRL and tensordict leaves about a thousand of those per
    graph; not checking them on every call made the compiled update about 5% faster
    (``scripts/compile_guards.py``, docs/benchmarks.md). They can be dropped only where none
    of those objects changes after the first call, which ``compile_loss`` makes sure of by
    giving each loss its own compile cache; what changes while training runs (parameters,
    ``policy_noise``) are tensors changed in place, and a new batch size is a new shape.
    """
    return [entry.guard_type in TENSOR_AND_STATE_GUARDS for entry in entries]


def own_code(function: Callable) -> Callable:
    """``function`` behind a wrapper whose code object is new and used by nothing else.

    torch.compile keeps its compiled graphs on the code object of the function it compiles.
    TorchRL wraps every loss method of every ``LossModule`` in one function, so without this
    the critic and the actor loss of every agent in the process share one cache: each call
    checks the other graphs' guards first, and only those guards keep agents apart.
    """

    def call(*args, **kwargs):
        return function(*args, **kwargs)

    call.__code__ = call.__code__.replace()
    return call


def compile_loss(
    loss: Callable,
    backend: str,
    options: dict | None = None,
    graph_pass: CpuBackwardPass | None = None,
    guards: str = "tensors",
) -> Callable:
    """``torch.compile(loss, backend=backend, options=options)``, with ``graph_pass`` for inductor.

    ``loss`` is compiled through ``own_code``, so its graphs are its own. ``guards="tensors"``
    keeps only the guards of ``keep_tensor_and_state_guards``: ``loss`` must then be a bound
    method whose object changes only through tensors updated in place (``TD3Agent``'s
    losses); ``"all"`` keeps dynamo's own. ``graph_pass`` defaults to ``CpuBackwardPass()``
    with both rewrites. It and dynamo's ``RECOMPILE_LIMIT`` only matter while a graph is
    compiled, so they are set around each call rather than process-wide.
    """
    if guards not in GUARDS:
        raise ValueError(f"guards={guards!r}: must be one of {', '.join(GUARDS)}")
    if guards == "tensors":
        options = {**(options or {}), "guard_filter_fn": keep_tensor_and_state_guards}
    compiled = torch.compile(own_code(loss), backend=backend, options=options)
    if backend != "inductor":
        graph_pass = None
    elif graph_pass is None:
        graph_pass = CpuBackwardPass()

    inductor_config, dynamo_config = torch._inductor.config, torch._dynamo.config

    @functools.wraps(loss)
    def call(*args, **kwargs):
        # set and restored by hand rather than by two config.patch contexts, which cost
        # more per call
        saved = inductor_config.joint_custom_pre_pass, dynamo_config.recompile_limit
        try:
            inductor_config.joint_custom_pre_pass = graph_pass
            dynamo_config.recompile_limit = RECOMPILE_LIMIT
            return compiled(*args, **kwargs)
        finally:
            inductor_config.joint_custom_pre_pass, dynamo_config.recompile_limit = saved

    return call


@functools.cache
def inductor_failure() -> str | None:
    """Why inductor cannot compile on this machine (``None`` when it can), in one line.

    Inductor builds its CPU kernels with a C++ compiler; on a machine without a working one
    (``$CXX``, ``g++``, ``clang++``, ...) the first compiled call would fail. Inductor's own
    search finds that out before training starts, in well under a second.
    """
    from torch._inductor.cpp_builder import get_cpp_compiler

    try:
        get_cpp_compiler()
    except Exception as error:  # InvalidCxxCompiler, or the OS's error running one
        return f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}"
    return None


def compile_or_fall_back(backend: str) -> bool:
    """Whether a run that asks to compile with ``backend`` does: yes, unless it asks for
    inductor and inductor cannot compile here; then a one-line warning on stderr says so and
    the run goes on eager (``False``)."""
    if backend != "inductor":
        return True
    failure = inductor_failure()
    if failure is None:
        return True
    print(
        f"warning: compile=true: inductor cannot compile on this machine ({failure}); "
        "running eager (install a C++ compiler, or set compile_backend=aot_eager or "
        "compile=false to silence this)",
        file=sys.stderr,
    )
    return False
