"""``python -m walker_rl.bench``: measure the pipeline's throughput, print a table, write JSON.

python -m walker_rl.bench                 # the default run: every section
python -m walker_rl.bench --quick         # a smoke test of every figure (CI), not a measurement
python -m walker_rl.bench --only samplers  # one section (env, updates, end_to_end, short_run,
                                           # arithmetic, samplers), under a minute for samplers
python -m walker_rl.bench --out my.json --threads 2
python -m walker_rl.bench --only end_to_end --loops default_loop_fps default_fork_loop_fps
python -m walker_rl.bench --device cuda   # networks, updates and batches on the GPU, SB3's too
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, replace
from datetime import date, datetime, timezone
from pathlib import Path

import torch

from walker_rl.bench import SMOKE_TEST, end_to_end, measure, samplers
from walker_rl.bench.measure import BenchSettings
from walker_rl.config import (
    COMPILE_BACKENDS,
    DEFAULT_COMPILE_BACKEND,
    PRIORITISED_SAMPLERS,
    ConfigError,
    check_device,
)
from walker_rl.devices import resolve_device

QUICK = BenchSettings(
    repeats=1,
    env_steps=500,
    collector_frames=200,
    updates=20,
    e2e_frames=300,
    e2e_repeats=1,
    sampler_items=200_000,
    samples=200,
    sampler_rounds=1,
)


SECTIONS = ("env", "updates", "end_to_end", "short_run", "arithmetic", "samplers")


def run_all(
    settings: BenchSettings,
    log: Callable[[str], None] = print,
    sections: tuple[str, ...] = SECTIONS,
    loops: tuple[str, ...] | None = None,
) -> dict:
    """The benchmark's figures of ``sections`` (all by default), as one JSON-ready dict;
    ``loops`` limits the end-to-end section to those of ``END_TO_END_LOOPS``."""
    figures: dict[str, float | None] = {}

    def record(name: str, value: float | None) -> None:
        figures[name] = value
        log(f"  {name:<48} {_fmt(value)}")

    if "env" in sections:
        log("env and collection")
        record("env_steps_per_s", measure.env_steps_per_second(settings))
        record("collector_fps_batch1", measure.collector_frames_per_second(settings, 1))
        record("collector_fps_batch10", measure.collector_frames_per_second(settings, 10))
    if "updates" in sections:
        _updates(settings, record, log)
    if "end_to_end" in sections:
        _end_to_end(settings, record, log, loops or END_TO_END_LOOPS)
    if "short_run" in sections:
        log(f"a whole python train.py process of {settings.e2e_frames:,} frames (seconds, in turn)")
        for kind, seconds in end_to_end.short_runs(settings).items():
            record(f"short_run_seconds_{kind}", seconds)
    if "arithmetic" in sections:
        log("arithmetic")
        record("flops_per_update_b100", measure.flops_per_update(settings, 100))
        record("matmul_gflops_1024", measure.matmul_gflops(settings, 1024))
        for dtype in ("float32", "bfloat16"):  # agent.hidden_matmul_dtype's two products
            record(f"hidden_product_us_{dtype}", measure.hidden_product_us(settings, dtype))
    if "samplers" in sections:
        log(f"replay sampling at {settings.sampler_items:,} items (batch {settings.batch_size})")
        for name, value in samplers.sampler_at_scale(settings).items():
            record(f"sampler_{name}", value)

    ratios = {name: value for name, value in _ratios(figures).items() if value is not NOT_RUN}
    log("ratios")
    for name, value in ratios.items():
        log(f"  {name:<48} {_fmt(value)}")
    return {"figures": figures, "ratios": ratios}


def _updates(settings: BenchSettings, record, log) -> None:
    log("updates (sample + TD3 update)")
    for batch_size in (100, 512):
        for sampler in ("uniform", "fade"):
            value = measure.update_steps_per_second(settings, batch_size, sampler)
            record(f"update_per_s_b{batch_size}_{sampler}", value)
        record(
            f"plain_update_per_s_b{batch_size}",
            measure.plain_update_steps_per_second(settings, batch_size),
        )
    # TD3-FORK (agent=fork) against TD3's update_per_s_b100_uniform above
    record(
        "fork_update_per_s_b100_uniform",
        measure.update_steps_per_second(settings, 100, "uniform", kind="fork"),
    )
    for backend in COMPILE_BACKENDS:
        record(
            f"update_per_s_b100_uniform_compiled_{backend}",
            measure.update_steps_per_second(settings, 100, "uniform", compile_backend=backend),
        )
    record(  # agent.hidden_matmul_dtype=bfloat16: the 400 -> 300 products in bfloat16
        f"update_per_s_b100_uniform_compiled_{DEFAULT_COMPILE_BACKEND}_bfloat16",
        measure.update_steps_per_second(
            replace(settings, hidden_matmul_dtype="bfloat16"),
            100,
            "uniform",
            compile_backend=DEFAULT_COMPILE_BACKEND,
        ),
    )
    record(  # the top of the paper's batch-size schedules
        f"update_per_s_b512_uniform_compiled_{DEFAULT_COMPILE_BACKEND}",
        measure.update_steps_per_second(
            settings, 512, "uniform", compile_backend=DEFAULT_COMPILE_BACKEND
        ),
    )


def end_to_end_loops(settings: BenchSettings) -> dict[str, Callable[[], float | None]]:
    """The end-to-end section's loops by figure name, each a call that returns frames/s."""
    return {
        "train_loop_fps": lambda: end_to_end.train_loop_frames_per_second(settings),
        "sb3_fps": lambda: end_to_end.sb3_frames_per_second(settings),
        "train_loop_fps_batch10": lambda: end_to_end.train_loop_frames_per_second(
            settings, frames_per_batch=10
        ),
        "train_loop_fps_compiled": lambda: end_to_end.train_loop_frames_per_second(
            settings, frames_per_batch=10, compile_backend=DEFAULT_COMPILE_BACKEND
        ),
        # python train.py's recipe, and SB3 taking as many updates per frame
        "default_loop_fps": lambda: end_to_end.default_loop_frames_per_second(settings),
        "sb3_fps_default_updates_per_frame": lambda: end_to_end.sb3_frames_per_second(
            settings, end_to_end.default_updates_per_frame()
        ),
        # the same with every product in float32 (the default's auto picks bfloat16 on a CPU
        # with bfloat16 instructions)
        "default_loop_fps_float32": lambda: end_to_end.default_loop_frames_per_second(
            settings, hidden_matmul_dtype="float32"
        ),
        # python train.py agent=fork: what TD3-FORK costs per frame on the same recipe
        "default_fork_loop_fps": lambda: end_to_end.default_loop_frames_per_second(
            settings, "fork"
        ),
    }


END_TO_END_LOOPS = tuple(end_to_end_loops(BenchSettings()))


def _end_to_end(settings: BenchSettings, record, log, only: tuple[str, ...]) -> None:
    log("end to end (in turn)")
    loops = {name: run for name, run in end_to_end_loops(settings).items() if name in only}
    runs: dict[str, list[float | None]] = {name: [] for name in loops}
    for _ in range(settings.e2e_repeats):  # in turn, so that a slow spell hits them all
        for name, run in loops.items():
            runs[name].append(run())
    for name, values in runs.items():
        record(name, _median(values))


NOT_RUN = "not run"  # a ratio whose figures belong to sections this run left out


def _ratios(figures: dict[str, float | None]) -> dict[str, float | None | str]:
    """Every ratio: None where a figure is None (SB3 not installed), NOT_RUN where one is
    missing (its section was not run)."""
    compiled = f"update_per_s_b100_uniform_compiled_{DEFAULT_COMPILE_BACKEND}"
    gflops_figures = ("update_per_s_b100_uniform", "flops_per_update_b100", "matmul_gflops_1024")
    update_gflops: float | None | str = NOT_RUN
    if all(name in figures for name in gflops_figures):
        update, flops, peak = (figures[name] for name in gflops_figures)
        update_gflops = _divide(None if update is None else update * flops / 1e9, peak)
    ratios = {
        "update_vs_plain_b100": _ratio(
            figures, "update_per_s_b100_uniform", "plain_update_per_s_b100"
        ),
        "update_vs_plain_b512": _ratio(
            figures, "update_per_s_b512_uniform", "plain_update_per_s_b512"
        ),
        "fork_vs_td3_update_b100": _ratio(
            figures, "fork_update_per_s_b100_uniform", "update_per_s_b100_uniform"
        ),
        **{
            f"compiled_{backend}_vs_eager_b100": _ratio(
                figures,
                f"update_per_s_b100_uniform_compiled_{backend}",
                "update_per_s_b100_uniform",
            )
            for backend in COMPILE_BACKENDS
        },
        "compiled_vs_plain_b100": _ratio(figures, compiled, "plain_update_per_s_b100"),
        # the same arithmetic but for the rounding of the 400 -> 300 products to bfloat16
        "compiled_bfloat16_vs_plain_b100": _ratio(
            figures, f"{compiled}_bfloat16", "plain_update_per_s_b100"
        ),
        "compiled_bfloat16_vs_compiled_b100": _ratio(figures, f"{compiled}_bfloat16", compiled),
        "compiled_vs_plain_b512": _ratio(
            figures,
            f"update_per_s_b512_uniform_compiled_{DEFAULT_COMPILE_BACKEND}",
            "plain_update_per_s_b512",
        ),
        "train_loop_vs_sb3": _ratio(figures, "train_loop_fps", "sb3_fps"),
        "train_loop_compiled_vs_sb3": _ratio(figures, "train_loop_fps_compiled", "sb3_fps"),
        "default_loop_vs_sb3_same_updates_per_frame": _ratio(
            figures, "default_loop_fps", "sb3_fps_default_updates_per_frame"
        ),
        "default_loop_float32_vs_sb3_same_updates_per_frame": _ratio(
            figures, "default_loop_fps_float32", "sb3_fps_default_updates_per_frame"
        ),
        "default_loop_vs_default_loop_float32": _ratio(
            figures, "default_loop_fps", "default_loop_fps_float32"
        ),
        "default_fork_loop_vs_default_loop": _ratio(
            figures, "default_fork_loop_fps", "default_loop_fps"
        ),
        # the share of python train.py's time per frame that collection alone takes (the
        # collector with the noisy actor, 10 frames per batch): the most an asynchronous
        # collector, stepping the env in another process beside the updates, could hide
        "collection_share_of_default_loop": _ratio(
            figures, "default_loop_fps", "collector_fps_batch10"
        ),
        "update_gflops_vs_matmul_peak": update_gflops,
        # time of the 400 -> 300 product, forward and backward: bfloat16 / float32
        "hidden_product_time_bfloat16_vs_float32": _ratio(
            figures, "hidden_product_us_bfloat16", "hidden_product_us_float32"
        ),
        # speed of a short compiled run against eager: eager's seconds / compiled's
        **{
            f"short_run_{kind}_vs_eager": _ratio(
                figures, "short_run_seconds_eager", f"short_run_seconds_{kind}"
            )
            for kind in end_to_end.SHORT_RUN_KINDS
            if kind != "eager"
        },
    }
    # replay sampling: each sampler's time against the uniform sampler's (lower is better);
    # for the prioritised ones also sample + update_priority against the uniform sample alone
    for sampler in ("fade", *PRIORITISED_SAMPLERS):
        for what in ("sample", "index"):
            ratios[f"{sampler}_vs_uniform_{what}_time"] = _ratio(
                figures, f"sampler_{sampler}_{what}_us", f"sampler_uniform_{what}_us"
            )
    for sampler in PRIORITISED_SAMPLERS:
        ratios[f"{sampler}_sample_update_vs_uniform_sample_time"] = _ratio(
            figures, f"sampler_{sampler}_sample_update_us", "sampler_uniform_sample_us"
        )
    ratios["buffer_memory_vs_raw"] = _ratio(
        figures, "sampler_buffer_rss_mb", "sampler_buffer_raw_mb"
    )
    return ratios


def _median(values: list[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return statistics.median(present) if present else None


def _ratio(
    figures: dict[str, float | None], numerator: str, denominator: str
) -> float | None | str:
    if numerator not in figures or denominator not in figures:
        return NOT_RUN
    return _divide(figures[numerator], figures[denominator])


def _divide(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None or b == 0 else a / b


def _fmt(value: float | None) -> str:
    if value is None:
        return "n/a"
    return f"{value:,.3g}" if abs(value) < 100 else f"{value:,.0f}"


def machine(device: str = "cpu") -> dict:
    """Where and when the figures were taken; the GPU's name only where ``device`` is one
    (asking for it would start CUDA in a CPU run)."""
    return {
        "date": date.today().isoformat(),
        "utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "commit": _commit(),
        "load_average_1min": os.getloadavg()[0],
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "device": device,
        "gpu": torch.cuda.get_device_name(device) if device.startswith("cuda") else None,
    }


def _commit() -> str | None:
    """The checkout's commit, with ``+changes`` if its tracked files differ; None outside git."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True
        )
        changed = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
        )
    except OSError:
        return None
    if head.returncode != 0:
        return None
    return head.stdout.strip() + ("+changes" if changed.stdout.strip() else "")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m walker_rl.bench", description=__doc__.split("\n")[0]
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="a smoke test: tiny sizes, checks that every figure runs (not a measurement)",
    )
    parser.add_argument(
        "--only",
        nargs="+",
        choices=SECTIONS,
        metavar="SECTION",
        help=f"run only these sections, of {', '.join(SECTIONS)} (default: all)",
    )
    parser.add_argument(
        "--loops",
        nargs="+",
        choices=END_TO_END_LOOPS,
        metavar="LOOP",
        help="with the end_to_end section: time only these loops, in turn, of "
        f"{', '.join(END_TO_END_LOOPS)} (default: all)",
    )
    parser.add_argument(
        "--out", default="bench.json", help="where to write the JSON (default bench.json)"
    )
    parser.add_argument(
        "--threads", type=int, default=1, help="torch threads (default 1, as train.py)"
    )
    parser.add_argument(
        "--device",
        default="cpu",
        help="where every timed loop keeps its networks and batches: cpu (default), auto, cuda "
        "or cuda:N; the env steps on the CPU",
    )
    args = parser.parse_args(argv)
    if args.threads < 1:
        parser.error(f"--threads={args.threads}: must be at least 1")
    try:
        check_device(args.device)
    except ConfigError as error:
        parser.error(f"--{error}")
    torch.set_num_threads(args.threads)
    warnings.filterwarnings("ignore")
    settings = replace(QUICK if args.quick else BenchSettings(), device=resolve_device(args.device))
    sections = tuple(name for name in SECTIONS if name in (args.only or SECTIONS))
    if args.loops and "end_to_end" not in sections:
        parser.error("--loops: times end-to-end loops, but --only leaves out end_to_end")
    loops = tuple(args.loops or END_TO_END_LOOPS)
    if args.quick:
        print(SMOKE_TEST)
    start = time.perf_counter()
    result = {
        "smoke_test": args.quick,
        **({"note": SMOKE_TEST} if args.quick else {}),
        "machine": machine(settings.device),
        "settings": asdict(settings),
        "sections": list(sections),
        "loops": list(loops),
        **run_all(settings, sections=sections, loops=loops),
    }
    result["seconds"] = time.perf_counter() - start
    if args.quick:
        print(SMOKE_TEST)
    with open(args.out, "w") as file:
        json.dump(result, file, indent=2)
    print(f"wrote {args.out} ({result['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
