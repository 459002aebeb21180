"""``python -m walker_rl.bench --quick`` runs every measurement and writes them all."""

import json
import math
import subprocess
import sys

import torch

from walker_rl.bench import measure
from walker_rl.bench.measure import BenchSettings

FIGURES = {
    "env_steps_per_s",
    "collector_fps_batch1",
    "collector_fps_batch10",
    "update_per_s_b100_uniform",
    "update_per_s_b100_fade",
    "update_per_s_b512_uniform",
    "update_per_s_b512_fade",
    "plain_update_per_s_b100",
    "plain_update_per_s_b512",
    "update_per_s_b100_uniform_compiled_aot_eager",
    "update_per_s_b100_uniform_compiled_inductor",
    "update_per_s_b512_uniform_compiled_inductor",
    "train_loop_fps",
    "sb3_fps",
    "train_loop_fps_batch10",
    "train_loop_fps_compiled",
    "flops_per_update_b100",
    "matmul_gflops_1024",
    "sampler_items",
    "sampler_uniform_sample_us",
    "sampler_fade_sample_us",
    "sampler_uniform_index_us",
    "sampler_fade_index_us",
    "sampler_buffer_raw_mb",
    "sampler_buffer_rss_mb",
}
RATIOS = {
    "update_vs_plain_b100",
    "update_vs_plain_b512",
    "compiled_aot_eager_vs_eager_b100",
    "compiled_inductor_vs_eager_b100",
    "compiled_vs_plain_b100",
    "compiled_vs_plain_b512",
    "train_loop_vs_sb3",
    "train_loop_compiled_vs_sb3",
    "update_gflops_vs_matmul_peak",
    "fade_vs_uniform_sample_time",
    "fade_vs_uniform_index_time",
    "buffer_memory_vs_raw",
}


def test_quick_bench_writes_every_figure(tmp_path):
    out = tmp_path / "bench.json"
    done = subprocess.run(
        [sys.executable, "-m", "walker_rl.bench", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(out.read_text())
    assert set(result["figures"]) == FIGURES
    assert set(result["ratios"]) == RATIOS
    for name, value in {**result["figures"], **result["ratios"]}.items():
        assert isinstance(value, float | int) and math.isfinite(value) and value > 0, name
    assert result["figures"]["sampler_items"] == 200_000
    # 200k transitions of (24 + 4 + 24 + 1) float32 and two bools, plus the storage's own
    # int64 index if it keeps one
    bytes_per_item = result["figures"]["sampler_buffer_raw_mb"] * 1e6 / 200_000
    assert 53 * 4 + 2 <= bytes_per_item <= 53 * 4 + 2 + 8
    assert result["machine"]["threads"] == 1
    assert "update_per_s_b100_uniform" in done.stdout


def test_bench_rejects_bad_threads():
    done = subprocess.run(
        [sys.executable, "-m", "walker_rl.bench", "--threads", "0"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2
    assert "--threads=0: must be at least 1" in done.stderr


def test_the_train_loop_keeps_the_benchmarks_thread_count():
    """train() sets torch's threads from its config; the figures after it must not drop to 1."""
    previous = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        fps = measure.train_loop_frames_per_second(BenchSettings(e2e_frames=150))
        assert fps > 0
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(previous)


def test_steady_rate_times_the_episodes_after_the_first_update():
    rows = [
        {"frames": 60.0, "wall_time": 1.0},  # before the first update at frame 100
        {"frames": 150.0, "wall_time": 5.0},  # the episode in which updates (compiling) began
        {"frames": 900.0, "wall_time": 12.0},
        {"frames": 2000.0, "wall_time": 25.0},
    ]
    assert measure.steady_rate(rows, 100, 2000, 30.0) == (2000 - 150) / (25 - 5)
    # a window under half of the run's frames falls back to the whole run
    assert measure.steady_rate(rows[:3], 100, 2000, 30.0) == 2000 / 30.0
    assert measure.steady_rate(rows[:1], 100, 2000, 30.0) == 2000 / 30.0
