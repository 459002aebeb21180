"""Throughput benchmark of the training pipeline: ``python -m walker_rl.bench [--quick]``.

Every figure is measured in one command on one machine, with the same network sizes, batch
size and one update per frame, so that the ratios between them mean something. See
docs/benchmarks.md for the figures measured here and how to read them.
"""

SMOKE_TEST = (
    "SMOKE TEST (--quick): tiny sizes, to check that every figure runs; "
    "its figures and ratios are not measurements"
)
