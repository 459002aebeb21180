"""``python -m walker_rl.bench --quick`` runs every measurement and writes them all."""

import dataclasses
import json
import math
import subprocess
import sys

import pytest
import torch
from conftest import DEVICES, NEEDS_CUDA, ROOT
from forked_python import run_python

from walker_rl.bench import SMOKE_TEST, end_to_end, measure, samplers
from walker_rl.bench.measure import BenchSettings
from walker_rl.config import AgentConfig
from walker_rl.replay import make_replay_buffer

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
    "fork_update_per_s_b100_uniform",
    "update_per_s_b100_uniform_compiled_aot_eager",
    "update_per_s_b100_uniform_compiled_inductor",
    "update_per_s_b100_uniform_compiled_inductor_bfloat16",
    "update_per_s_b512_uniform_compiled_inductor",
    "train_loop_fps",
    "sb3_fps",
    "train_loop_fps_batch10",
    "train_loop_fps_compiled",
    "default_loop_fps",
    "sb3_fps_default_updates_per_frame",
    "default_loop_fps_float32",
    "default_fork_loop_fps",
    "short_run_seconds_eager",
    "short_run_seconds_default",
    "short_run_seconds_compiled_cold",
    "short_run_seconds_compiled_warm",
    "flops_per_update_b100",
    "matmul_gflops_1024",
    "hidden_product_us_float32",
    "hidden_product_us_bfloat16",
    "sampler_items",
    "sampler_uniform_sample_us",
    "sampler_fade_sample_us",
    "sampler_uniform_index_us",
    "sampler_fade_index_us",
    "sampler_lap_sample_us",
    "sampler_lap_index_us",
    "sampler_lap_sample_update_us",
    "sampler_lap_acceptance",
    "sampler_fade_lap_sample_us",
    "sampler_fade_lap_index_us",
    "sampler_fade_lap_sample_update_us",
    "sampler_fade_lap_acceptance",
    "sampler_buffer_raw_mb",
    "sampler_buffer_rss_mb",
}
RATIOS = {
    "update_vs_plain_b100",
    "update_vs_plain_b512",
    "fork_vs_td3_update_b100",
    "compiled_aot_eager_vs_eager_b100",
    "compiled_inductor_vs_eager_b100",
    "compiled_vs_plain_b100",
    "compiled_bfloat16_vs_plain_b100",
    "compiled_bfloat16_vs_compiled_b100",
    "compiled_vs_plain_b512",
    "train_loop_vs_sb3",
    "train_loop_compiled_vs_sb3",
    "default_loop_vs_sb3_same_updates_per_frame",
    "default_loop_float32_vs_sb3_same_updates_per_frame",
    "default_loop_vs_default_loop_float32",
    "default_fork_loop_vs_default_loop",
    "collection_share_of_default_loop",
    "short_run_default_vs_eager",
    "short_run_compiled_cold_vs_eager",
    "short_run_compiled_warm_vs_eager",
    "update_gflops_vs_matmul_peak",
    "hidden_product_time_bfloat16_vs_float32",
    "fade_vs_uniform_sample_time",
    "fade_vs_uniform_index_time",
    "lap_vs_uniform_sample_time",
    "lap_vs_uniform_index_time",
    "fade_lap_vs_uniform_sample_time",
    "fade_lap_vs_uniform_index_time",
    "lap_sample_update_vs_uniform_sample_time",
    "fade_lap_sample_update_vs_uniform_sample_time",
    "buffer_memory_vs_raw",
}
SAMPLER_FIGURES = {name for name in FIGURES if name.startswith("sampler_")}
SAMPLER_RATIOS = {name for name in RATIOS if name.endswith("_time")} | {"buffer_memory_vs_raw"}


SHORT_RUN_FIGURES = {name for name in FIGURES if name.startswith("short_run_")}
SHORT_RUN_RATIOS = {name for name in RATIOS if name.startswith("short_run_")}
# every section but these two, which the tests below run on their own: the samplers by
# --only, the short runs' whole train.py processes by the inductor cache test (their
# aggregation by a test of its own)
IN_PROCESS_SECTIONS = ["env", "updates", "end_to_end", "arithmetic"]


def quick_bench(tmp_path, *sections: str) -> tuple[subprocess.CompletedProcess, dict]:
    out = tmp_path / "bench.json"
    done = run_python(
        ["-m", "walker_rl.bench", "--quick", "--only", *sections, "--out", str(out)],
        cwd=ROOT,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return done, json.loads(out.read_text())


def test_quick_bench_writes_every_figure_of_its_sections(tmp_path):
    done, result = quick_bench(tmp_path, *IN_PROCESS_SECTIONS)
    assert result["sections"] == IN_PROCESS_SECTIONS
    assert set(result["figures"]) == FIGURES - SAMPLER_FIGURES - SHORT_RUN_FIGURES
    assert set(result["ratios"]) == RATIOS - SAMPLER_RATIOS - SHORT_RUN_RATIOS
    for name, value in {**result["figures"], **result["ratios"]}.items():
        assert isinstance(value, float | int) and math.isfinite(value) and value > 0, name
    assert result["machine"]["threads"] == 1
    assert "update_per_s_b100_uniform" in done.stdout
    # labelled as a smoke test, first and last, and in the JSON
    lines = done.stdout.strip().splitlines()
    assert lines[0] == SMOKE_TEST and SMOKE_TEST in lines[-2]
    assert result["smoke_test"] is True and result["note"] == SMOKE_TEST


def test_only_samplers_runs_that_section_alone(tmp_path):
    done, result = quick_bench(tmp_path, "samplers")
    assert result["sections"] == ["samplers"]
    assert set(result["figures"]) == SAMPLER_FIGURES
    assert set(result["ratios"]) == SAMPLER_RATIOS
    assert "env and collection" not in done.stdout
    for name, value in {**result["figures"], **result["ratios"]}.items():
        assert isinstance(value, float | int) and math.isfinite(value) and value > 0, name
    assert result["figures"]["sampler_items"] == 200_000
    # 200k transitions of (24 + 4 + 24 + 1) float32 and two bools, plus the storage's own
    # int64 index if it keeps one
    bytes_per_item = result["figures"]["sampler_buffer_raw_mb"] * 1e6 / 200_000
    assert 53 * 4 + 2 <= bytes_per_item <= 53 * 4 + 2 + 8
    for name in ("lap", "fade_lap"):
        assert 0 < result["figures"][f"sampler_{name}_acceptance"] <= 1


def test_short_runs_alternate_the_kinds_and_give_each_round_fresh_caches(monkeypatch):
    """What ``--only short_run`` records, with each whole train.py process replaced by a
    fixed duration (the processes themselves: the tests below)."""
    calls: list[tuple[str, str]] = []
    durations = {"eager": 10.0, "default": 10.5, "compiled_cold": 12.5, "compiled_warm": 8.0}

    def seconds(s, kind, cache_dir):
        calls.append((kind, cache_dir))
        return durations[kind] + len(calls) / 100  # later rounds slower: medians differ

    monkeypatch.setattr(end_to_end, "short_run_seconds", seconds)
    from walker_rl.bench.__main__ import run_all

    result = run_all(BenchSettings(e2e_repeats=3), log=lambda line: None, sections=("short_run",))
    kinds = [kind for kind, _ in calls]
    assert kinds == ["eager", "default", "compiled_cold", "compiled_warm"] * 3
    caches = [cache for _, cache in calls]
    assert caches[2::4] == caches[3::4]  # the warm run uses the cache its cold run filled
    assert len(set(caches[1::4]) | set(caches[2::4])) == 6  # the rest start from empty ones
    assert not set(caches[1::4]) & set(caches[2::4])
    assert result["figures"] == {
        "short_run_seconds_eager": 10.05,  # the middle of 10.01, 10.05, 10.09
        "short_run_seconds_default": 10.56,
        "short_run_seconds_compiled_cold": 12.57,
        "short_run_seconds_compiled_warm": 8.08,
    }
    assert set(result["ratios"]) == SHORT_RUN_RATIOS
    assert result["ratios"]["short_run_compiled_cold_vs_eager"] == pytest.approx(10.05 / 12.57)


def test_a_default_run_as_short_as_the_benchmarks_runs_eager(tmp_path):
    """At the benchmark's few frames ``python train.py`` itself runs eager (fewer frames than
    compile_min_frames): it leaves inductor's cache empty, which the compiled kinds fill (the
    cache test below)."""
    assert end_to_end.short_run_seconds(BenchSettings(e2e_frames=150), "default", str(tmp_path))
    assert not list(tmp_path.rglob("*"))


def test_help_and_the_ratios_of_sections_not_run():
    done = run_python(["-m", "walker_rl.bench", "--help"], cwd=ROOT)
    assert done.returncode == 0 and "--only" in done.stdout and "smoke test" in done.stdout
    from walker_rl.bench.__main__ import SECTIONS, _ratios

    assert "samplers" in SECTIONS
    # a ratio whose figure is None (SB3 not installed) is kept as None; one whose section
    # did not run is left out of the JSON by run_all
    ratios = _ratios({"train_loop_fps": 100.0, "sb3_fps": None})
    assert ratios["train_loop_vs_sb3"] is None
    assert ratios["update_vs_plain_b100"] == "not run"


def test_sampler_priorities_are_heavy_tailed_and_acceptance_exact():
    generator = torch.Generator().manual_seed(0)
    errors = samplers.td_errors(200_000, generator).abs()
    assert 0.5 < errors.median() < 2.0  # most |TD| near the floor of 1
    assert errors.max() > 50  # a Student-t(3) tail, not a Gaussian's
    buffer = make_replay_buffer(1000, "fade_lap")
    buffer.extend(measure.random_transitions(1000))
    buffer.update_priority(torch.arange(1000), samplers.td_errors(1000, generator))
    sampler = buffer.sampler
    accepted = sampler.acceptance_rate(1000)
    # rejection keeps a candidate with probability weight / bound; estimate it by drawing
    ranks = torch.randint(1, 1001, (200_000,), generator=generator)
    slots = sampler._storage_index(ranks, 1000, 1000)
    fade = torch.tanh(sampler.fade * (ranks / 1000) ** 2) / math.tanh(sampler.fade)
    kept = (sampler.priority[slots] * fade / sampler._bound).mean()
    assert abs(float(kept) - accepted) < 0.01


def test_bench_rejects_bad_threads():
    done = run_python(["-m", "walker_rl.bench", "--threads", "0"], cwd=ROOT)
    assert done.returncode == 2
    assert "--threads=0: must be at least 1" in done.stderr


def test_bench_rejects_loops_without_their_section(capsys):
    """--loops with an --only that leaves out end_to_end would time nothing: a one-line error."""
    from walker_rl.bench.__main__ import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--only", "samplers", "--loops", "default_loop_fps"])
    assert exit_info.value.code == 2
    assert (
        capsys.readouterr()
        .err.strip()
        .splitlines()[-1]
        .endswith("error: --loops: times end-to-end loops, but --only leaves out end_to_end")
    )


BAD_DEVICES = ["tpu", "cuda:x"] + ([] if torch.cuda.is_available() else ["cuda"])


@pytest.mark.parametrize("device", BAD_DEVICES)
def test_bench_rejects_a_device_it_cannot_use_in_one_line(device):
    done = run_python(["-m", "walker_rl.bench", "--quick", "--device", device], cwd=ROOT)
    assert done.returncode == 2
    assert (
        done.stderr.strip()
        .splitlines()[-1]
        .startswith(f"python -m walker_rl.bench: error: --device={device}: ")
    )


@pytest.mark.parametrize("device", DEVICES)
def test_both_of_our_loops_run_on_the_benchmarks_device(device, monkeypatch):
    """train.py's own default is device=auto (the GPU where there is one): the benchmark must
    not time our loops on a GPU and SB3's on the CPU, or the other way round."""
    ran = []
    monkeypatch.setattr(end_to_end, "_steady_frames_per_second", lambda config: ran.append(config))
    settings = BenchSettings(e2e_frames=700, device=device)
    end_to_end.train_loop_frames_per_second(settings)
    end_to_end.default_loop_frames_per_second(settings)
    assert [config.device for config in ran] == [device, device]
    assert f"device={device}" in end_to_end.default_recipe_overrides(settings)  # short runs
    assert measure.bench_agent(settings).device == torch.device(device)
    assert next(measure.plain_td3(settings).actor.parameters()).device.type == device


@NEEDS_CUDA
def test_quick_bench_on_cuda_writes_every_figure_of_its_sections(tmp_path):
    out = tmp_path / "bench.json"
    command = [sys.executable, "-m", "walker_rl.bench", "--quick", "--device", "cuda"]
    done = subprocess.run(
        [*command, "--out", str(out)], capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(out.read_text())
    assert result["settings"]["device"] == "cuda" and result["machine"]["gpu"]
    assert set(result["figures"]) == FIGURES
    for name, value in result["figures"].items():
        assert isinstance(value, float | int) and math.isfinite(value) and value > 0, name


def test_the_train_loop_keeps_the_benchmarks_thread_count():
    """train() sets torch's threads from its config; the figures after it must not drop to 1."""
    previous = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        fps = end_to_end.train_loop_frames_per_second(BenchSettings(e2e_frames=150))
        assert fps > 0
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(previous)


def test_steady_rate_times_the_batches_from_the_warm_frame_on():
    clock = [(10, 0.5), (100, 1.0), (300, 9.0), (900, 12.0), (2000, 25.0)]
    assert end_to_end.steady_rate(clock, 300) == (2000 - 300) / (25.0 - 9.0)
    assert end_to_end.steady_rate(clock, 250) == (2000 - 300) / (25.0 - 9.0)
    with pytest.raises(ValueError, match="fewer than two batch ends at or after frame 2000"):
        end_to_end.steady_rate(clock, 2000)


@pytest.mark.parametrize(
    ("learning_starts", "batch_size", "total_frames", "first_update", "warmed"),
    [(100, 100, 2000, 100, True), (50, 100, 2000, 100, True), (500, 100, 2000, 500, True)]
    + [(100, 100, 300, 100, False), (100, 100, 150, 100, False)],
)
def test_both_loops_are_timed_from_one_window_start(
    learning_starts, batch_size, total_frames, first_update, warmed
):
    """WARM_FRAMES after the first update (at learning_starts, once a batch is stored), or
    the first update itself when the run ends before that."""
    agent = AgentConfig(learning_starts=learning_starts, batch_size=batch_size)
    start = first_update + (end_to_end.WARM_FRAMES if warmed else 0)
    assert end_to_end.steady_window_start(agent, total_frames) == start


def test_the_loop_is_timed_by_its_own_batches(monkeypatch):
    """train() reports every collector batch to on_batch, with the frames so far."""
    seen = []
    monkeypatch.setattr(
        end_to_end, "steady_rate", lambda clock, from_frame: seen.append(clock) or 1.0
    )
    end_to_end.train_loop_frames_per_second(BenchSettings(e2e_frames=150), frames_per_batch=10)
    (clock,) = seen
    assert [frames for frames, _ in clock] == list(range(10, 151, 10))
    seconds = [at for _, at in clock]
    assert seconds == sorted(seconds)


def test_the_default_loop_figure_runs_what_python_train_py_runs(monkeypatch):
    from walker_rl.compose import compose_train_config

    ran = []
    monkeypatch.setattr(end_to_end, "_steady_frames_per_second", lambda config: ran.append(config))
    end_to_end.default_loop_frames_per_second(measure.BenchSettings(e2e_frames=700))
    (config,) = ran
    default = compose_train_config()
    assert config.total_frames == 700 and config.logger.backend == "none"
    assert config.agent == default.agent and config.replay == default.replay
    assert config.schedule == default.schedule and config.checkpoint == default.checkpoint
    assert config.replay.sampler == "lap" and config.compile
    assert config.agent.updates_per_frame == end_to_end.default_updates_per_frame() == 4


def test_the_fork_loop_figure_runs_python_train_py_agent_fork(monkeypatch):
    """The FORK figure is the default's recipe with FORK's losses, nothing else changed."""
    from walker_rl.compose import compose_train_config

    ran = []
    monkeypatch.setattr(end_to_end, "_steady_frames_per_second", lambda config: ran.append(config))
    settings = measure.BenchSettings(e2e_frames=700)
    end_to_end.default_loop_frames_per_second(settings)
    end_to_end.default_loop_frames_per_second(settings, "fork")
    td3, fork = ran
    assert (td3.agent.kind, fork.agent.kind) == ("td3", "fork")
    assert fork.agent == compose_train_config(["agent=fork"]).agent
    assert fork.replay == td3.replay and fork.schedule == td3.schedule
    assert fork.compile == td3.compile and fork.total_frames == td3.total_frames == 700


def test_the_float32_loop_figure_changes_only_the_hidden_products(monkeypatch):
    ran = []
    monkeypatch.setattr(end_to_end, "_steady_frames_per_second", lambda config: ran.append(config))
    settings = measure.BenchSettings(e2e_frames=700)
    end_to_end.default_loop_frames_per_second(settings)
    end_to_end.default_loop_frames_per_second(settings, hidden_matmul_dtype="float32")
    default, full_precision = ran
    assert default.agent.hidden_matmul_dtype == "auto"
    assert full_precision.agent == dataclasses.replace(default.agent, hidden_matmul_dtype="float32")
    assert full_precision.replay == default.replay
    assert full_precision.schedule == default.schedule


def test_loops_limits_the_end_to_end_section_and_keeps_its_ratio(monkeypatch):
    """--loops default_loop_fps default_fork_loop_fps times those two in turn and nothing else."""
    from walker_rl.bench.__main__ import END_TO_END_LOOPS, run_all

    ran = []

    def default_loop(settings, agent="td3"):
        ran.append(agent)
        return {"td3": 20.0, "fork": 8.0}[agent]

    monkeypatch.setattr(end_to_end, "default_loop_frames_per_second", default_loop)
    loops = ("default_loop_fps", "default_fork_loop_fps")
    assert set(loops) < set(END_TO_END_LOOPS)
    result = run_all(
        BenchSettings(e2e_repeats=2), log=lambda line: None, sections=("end_to_end",), loops=loops
    )
    assert ran == ["td3", "fork", "td3", "fork"]
    assert result["figures"] == {"default_loop_fps": 20.0, "default_fork_loop_fps": 8.0}
    assert result["ratios"] == {"default_fork_loop_vs_default_loop": 0.4}


def test_a_second_compiled_run_reuses_the_first_runs_inductor_cache(tmp_path):
    """The short-run figures rest on inductor's on-disk cache: a first compiled run fills it,
    and a second one finds every graph there (a custom graph pass without a cache key would
    make inductor skip the cache and compile again)."""
    settings = BenchSettings(e2e_frames=150)

    def cached_graphs() -> set[str]:
        return {path.name for path in (tmp_path / "fxgraph").rglob("*") if path.is_file()}

    assert end_to_end.short_run_seconds(settings, "compiled_cold", str(tmp_path)) > 0
    first = cached_graphs()
    assert first, "the first compiled run wrote no graph into inductor's cache"
    assert end_to_end.short_run_seconds(settings, "compiled_warm", str(tmp_path)) > 0
    assert cached_graphs() == first


def test_the_loops_timed_against_sb3_score_no_checkpoints(monkeypatch):
    """SB3's settings: no best.pt scoring rounds inside the paper's-TD3 loop's window."""
    ran = []
    monkeypatch.setattr(end_to_end, "_steady_frames_per_second", lambda config: ran.append(config))
    end_to_end.train_loop_frames_per_second(BenchSettings(e2e_frames=700), frames_per_batch=10)
    (config,) = ran
    assert config.checkpoint.best_eval_episodes == 0 and config.frames_per_batch == 10
