"""``python -m walker_rl.bench``: measure the pipeline's throughput, print a table, write JSON.

python -m walker_rl.bench                 # the default run, a few minutes
python -m walker_rl.bench --quick         # a smoke run of every figure (CI)
python -m walker_rl.bench --out my.json --threads 2
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
import warnings
from dataclasses import asdict
from datetime import date

import torch

from walker_rl.bench import measure
from walker_rl.bench.measure import BenchSettings
from walker_rl.config import COMPILE_BACKENDS, DEFAULT_COMPILE_BACKEND

QUICK = BenchSettings(
    repeats=1,
    env_steps=500,
    collector_frames=200,
    updates=20,
    e2e_frames=300,
    e2e_repeats=1,
    sampler_items=200_000,
    samples=200,
)


def run_all(s: BenchSettings, log=print) -> dict:
    """Every figure of the benchmark, as one JSON-ready dict."""
    figures: dict[str, float | None] = {}

    def record(name: str, value: float | None) -> None:
        figures[name] = value
        log(f"  {name:<40} {_fmt(value)}")

    log("env and collection")
    record("env_steps_per_s", measure.env_steps_per_second(s))
    record("collector_fps_batch1", measure.collector_frames_per_second(s, 1))
    record("collector_fps_batch10", measure.collector_frames_per_second(s, 10))
    log("updates (sample + TD3 update)")
    for batch_size in (100, 512):
        for sampler in ("uniform", "fade"):
            value = measure.update_steps_per_second(s, batch_size, sampler)
            record(f"update_per_s_b{batch_size}_{sampler}", value)
        record(
            f"plain_update_per_s_b{batch_size}",
            measure.plain_update_steps_per_second(s, batch_size),
        )
    for backend in COMPILE_BACKENDS:
        record(
            f"update_per_s_b100_uniform_compiled_{backend}",
            measure.update_steps_per_second(s, 100, "uniform", compile_backend=backend),
        )
    record(  # the top of the paper's batch-size schedules
        f"update_per_s_b512_uniform_compiled_{DEFAULT_COMPILE_BACKEND}",
        measure.update_steps_per_second(s, 512, "uniform", compile_backend=DEFAULT_COMPILE_BACKEND),
    )
    log("end to end (in turn)")
    end_to_end = {
        "train_loop_fps": lambda: measure.train_loop_frames_per_second(s),
        "sb3_fps": lambda: measure.sb3_frames_per_second(s),
        "train_loop_fps_batch10": lambda: measure.train_loop_frames_per_second(
            s, frames_per_batch=10
        ),
        "train_loop_fps_compiled": lambda: measure.train_loop_frames_per_second(
            s, frames_per_batch=10, compile_backend=DEFAULT_COMPILE_BACKEND
        ),
    }
    runs: dict[str, list[float | None]] = {name: [] for name in end_to_end}
    for _ in range(s.e2e_repeats):  # in turn, so that a slow spell hits them all
        for name, run in end_to_end.items():
            runs[name].append(run())
    for name, values in runs.items():
        record(name, _median(values))
    log("arithmetic")
    record("flops_per_update_b100", measure.flops_per_update(s, 100))
    record("matmul_gflops_1024", measure.matmul_gflops(s, 1024))
    log(f"replay sampling at {s.sampler_items:,} items (batch {s.batch_size})")
    for name, value in measure.sampler_at_scale(s).items():
        record(f"sampler_{name}", value)

    ratios = {
        "update_vs_plain_b100": _ratio(
            figures["update_per_s_b100_uniform"], figures["plain_update_per_s_b100"]
        ),
        "update_vs_plain_b512": _ratio(
            figures["update_per_s_b512_uniform"], figures["plain_update_per_s_b512"]
        ),
        **{
            f"compiled_{backend}_vs_eager_b100": _ratio(
                figures[f"update_per_s_b100_uniform_compiled_{backend}"],
                figures["update_per_s_b100_uniform"],
            )
            for backend in COMPILE_BACKENDS
        },
        "compiled_vs_plain_b100": _ratio(
            figures[f"update_per_s_b100_uniform_compiled_{DEFAULT_COMPILE_BACKEND}"],
            figures["plain_update_per_s_b100"],
        ),
        "compiled_vs_plain_b512": _ratio(
            figures[f"update_per_s_b512_uniform_compiled_{DEFAULT_COMPILE_BACKEND}"],
            figures["plain_update_per_s_b512"],
        ),
        "train_loop_vs_sb3": _ratio(figures["train_loop_fps"], figures["sb3_fps"]),
        "train_loop_compiled_vs_sb3": _ratio(
            figures["train_loop_fps_compiled"], figures["sb3_fps"]
        ),
        "update_gflops_vs_matmul_peak": _ratio(
            figures["update_per_s_b100_uniform"] * figures["flops_per_update_b100"] / 1e9,
            figures["matmul_gflops_1024"],
        ),
        "fade_vs_uniform_sample_time": _ratio(
            figures["sampler_fade_sample_us"], figures["sampler_uniform_sample_us"]
        ),
        "fade_vs_uniform_index_time": _ratio(
            figures["sampler_fade_index_us"], figures["sampler_uniform_index_us"]
        ),
        "buffer_memory_vs_raw": _ratio(
            figures["sampler_buffer_rss_mb"], figures["sampler_buffer_raw_mb"]
        ),
    }
    log("ratios")
    for name, value in ratios.items():
        log(f"  {name:<40} {_fmt(value)}")
    return {"figures": figures, "ratios": ratios}


def _median(values: list[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return statistics.median(present) if present else None


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None or b == 0 else a / b


def _fmt(value: float | None) -> str:
    if value is None:
        return "n/a"
    return f"{value:,.3g}" if abs(value) < 100 else f"{value:,.0f}"


def machine() -> dict:
    return {
        "date": date.today().isoformat(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m walker_rl.bench", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--quick", action="store_true", help="tiny sizes: checks every figure runs")
    parser.add_argument(
        "--out", default="bench.json", help="where to write the JSON (default bench.json)"
    )
    parser.add_argument(
        "--threads", type=int, default=1, help="torch threads (default 1, as train.py)"
    )
    args = parser.parse_args(argv)
    if args.threads < 1:
        parser.error(f"--threads={args.threads}: must be at least 1")
    torch.set_num_threads(args.threads)
    warnings.filterwarnings("ignore")
    settings = QUICK if args.quick else BenchSettings()
    start = time.perf_counter()
    result = {"machine": machine(), "settings": asdict(settings), **run_all(settings)}
    result["seconds"] = time.perf_counter() - start
    with open(args.out, "w") as file:
        json.dump(result, file, indent=2)
    print(f"wrote {args.out} ({result['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
