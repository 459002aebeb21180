"""What dropping dynamo's structural guards would buy the compiled update (it is not used).

    python scripts/guard_filter.py [--updates 200] [--repeats 3] [--rounds 1] [--threads 1]

Before each compiled call dynamo checks guards over every TensorDict the loss touches. A
``guard_filter_fn`` can keep only the guards on tensors, Python values and global state and
drop the structural ones (classes, dict keys, identities). That is only safe if the compiled
code is the loss's own: TorchRL wraps every loss method in one shared function, so with the
structural guards gone ``value_loss`` calls would run ``actor_loss``'s graphs (which
``tests/test_compile.py`` catches), and the variant here gives each loss its own code object.
Timed in one process per variant, one after the other, inductor as ``TD3Agent`` compiles it,
with the plain-PyTorch update as the reference.
"""

from __future__ import annotations

from walker_rl.bench.measure import BenchSettings, plain_update_steps_per_second
from walker_rl.bench.variants import recompiled_with, update_rate, variant_main
from walker_rl.compiling import compile_loss

STRUCTURAL = frozenset(
    {
        "CLASS_MATCH",
        "TYPE_MATCH",
        "ID_MATCH",
        "MODULE_MATCH",
        "BUILTIN_MATCH",
        "CLOSURE_MATCH",
        "HASATTR",
        "SEQUENCE_LENGTH",
        "DICT_KEYS_MATCH",
        "DICT_CONTAINS",
        "DICT_NOT_CONTAINS",
        "NOT_PRESENT_IN_GENERIC_DICT",
        "DUPLICATE_INPUT",
    }
)
VARIANTS = {
    "TD3Agent's compiled update (all guards)": "all",
    "own code per loss, structural guards dropped": "filtered",
    "plain PyTorch (reference)": "plain",
}


def compiled_without_structural_guards(loss):
    def own_code(*args, **kwargs):
        return loss(*args, **kwargs)

    own_code.__code__ = own_code.__code__.replace()  # a new code object has its own cache
    keep = lambda entries: [e.guard_type not in STRUCTURAL for e in entries]  # noqa: E731
    return compile_loss(own_code, "inductor", options={"guard_filter_fn": keep})


HEADER = "update, batch 100, {threads} thread"  # the first column of the printed table


def time_variant(variant: str, updates: int, repeats: int) -> float:
    if variant == "plain":
        settings = BenchSettings()
        return plain_update_steps_per_second(settings, settings.batch_size)
    prepare = recompiled_with(compiled_without_structural_guards) if variant == "filtered" else None
    return update_rate(updates, repeats, prepare=prepare)


def main() -> None:
    description = __doc__.split("\n")[0]
    variant_main(__file__, description, VARIANTS, time_variant, HEADER)


if __name__ == "__main__":
    main()
