"""The variant table: medians, IQM with a bootstrap interval, censored runs, best.pt scores."""

import json
import shutil

import pytest
import yaml
from conftest import ROOT

from walker_rl.plot import _reached_target
from walker_rl.report import (
    bootstrap_interval,
    frames_table,
    interquartile_mean,
    long_run_table,
    main,
    variant_table,
    window_table,
)
from walker_rl.run_log import find_runs

CONTROL = ROOT / "results" / "paper_normal_fpb10"


def test_the_control_set_reads_as_its_logs_say():
    table = variant_table({"control": find_runs([CONTROL])}, cap=200)
    row = table.splitlines()[-1]
    # first episodes at 300 of its five seeds: 199, 60, 102, 116, 283
    assert "| control | 5 of 5 |" in row
    assert "| 116, 136.7 [" in row
    assert "23 / 100" in row  # falls over the five best.pt evaluations of 20 episodes


def test_a_run_short_of_the_cap_is_counted_at_the_cap_and_flagged():
    runs = find_runs([ROOT / "results" / "paper_normal"])  # seed 4 stopped at 169 below 300
    row = variant_table({"fpb1": runs}, cap=400).splitlines()[-1]
    assert "4 of 5 (1 stopped before the cap)" in row
    assert row.split("|")[3].strip().startswith("150, ")  # 107, 122, 150, 169, 400


@pytest.mark.parametrize("values", [[1, 2, 3, 4], [5, 5, 5, 5, 5], [3, 100, 7, 1, 9, 2]])
def test_the_bootstrap_interval_holds_the_statistic(values):
    low, high = bootstrap_interval(values)
    assert low <= interquartile_mean(values) <= high
    assert (low, high) == bootstrap_interval(values)  # fixed seed: the table reprints


def test_compare_from_the_command_line(capsys):
    assert main(["--compare", str(CONTROL)]) == 0
    assert "5 of 5" in capsys.readouterr().out
    assert main(["--compare", str(ROOT / "no_such_dir")]) == 2


def test_paths_with_one_label_are_one_variant(capsys):
    seeds = sorted(find_runs([CONTROL]))
    args = ["--compare", *map(str, seeds), *(["--label", "control"] * len(seeds))]
    assert main(args) == 0
    (row,) = [line for line in capsys.readouterr().out.splitlines() if "| control |" in line]
    assert "| control | 5 of 5 |" in row and "23 / 100" in row
    with pytest.raises(SystemExit):
        main(["--compare", str(CONTROL), "--label", "a", "--label", "b"])  # two labels, a path


def _write_episodes(run, rows):
    run.mkdir()
    lines = ["episode,return,fell,avg10,avg100"]
    lines += [f"{e},{ret},{fell},{a10},{a100}" for e, ret, fell, a10, a100 in rows]
    (run / "episodes.csv").write_text("\n".join(lines) + "\n")


def test_the_long_table_counts_falls_after_300_and_finds_solved(tmp_path):
    rows = [(e, 310.0, 0, 250.0 if e < 20 else 305.0, 200.0 + e) for e in range(1, 131)]
    rows[49] = (50, -100.0, 1, 305.0, 249.0)  # one fall after the first 300 (episode 20)
    _write_episodes(tmp_path / "seed0", rows)
    _write_episodes(tmp_path / "seed1", [(e, -100.0, 1, -100.0, -100.0) for e in range(1, 5)])
    table = long_run_table([tmp_path / "seed0", tmp_path / "seed1"], at=(50, 150))
    walking, falling = table.splitlines()[2:]
    # avg100 reaches 300 at episode 100 (200 + 100), the first episode with 100 behind it
    assert walking.endswith("| 20 | 1 of 110 | 249.0 | - | 330.0 | 100 | 130 |")
    assert falling.endswith("| - | - | - | - | -100.0 | not by 4 | 4 |")


def test_a_run_still_in_its_first_episode_is_skipped_by_name(tmp_path, capsys):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    finished = sweep / "0"
    finished.mkdir()
    for log in ("episodes.csv", "summary.json"):
        shutil.copy(CONTROL / "seed1" / log, finished / log)
    starting = sweep / "2"
    starting.mkdir()
    (starting / "episodes.csv").write_text("episode,frames,return\n")  # no summary.json yet
    assert main([str(sweep)]) == 0
    captured = capsys.readouterr()
    assert f"skipped {starting}: no summary.json yet" in captured.err
    assert f"| {finished} | 60 |" in captured.out  # seed 1 of the control: 300 at episode 60
    assert str(starting) not in captured.out
    assert main(["--compare", str(starting)]) == 2  # nothing left to tabulate


def test_compare_and_long_are_one_or_the_other():
    with pytest.raises(SystemExit) as stop:
        main(["--compare", "--long", str(CONTROL)])
    assert stop.value.code == 2


def test_the_window_table_sets_runs_side_by_side_episode_for_episode(tmp_path):
    _write_episodes(tmp_path / "a", [(e, 10.0 * e, e % 2, float(e), 0.0) for e in range(1, 11)])
    _write_episodes(tmp_path / "b", [(e, -100.0, 1, -100.0, -100.0) for e in range(1, 8)])
    first, second = window_table([tmp_path / "a", tmp_path / "b"], every=5).splitlines()[2:]
    # a: returns 10-50 then 60-100, falls on odd episodes; b stops at episode 7
    assert first == "| 1-5 | 30.0, 3, 5.0 | -100.0, 5, -100.0 |"
    assert second == "| 6-10 | 80.0, 2, 10.0 | -100.0, 2, -100.0 (to 7) |"


def test_the_frames_table_sets_runs_side_by_side_at_equal_frames(tmp_path):
    columns = "episode,frames,return,clipped_return,avg100"
    a = [columns] + [f"{e},{100 * e},{e},{10.0 * e},{e / 2}" for e in range(1, 9)]
    b = [columns] + [f"{e},{300 * e},-90,{-20.0 * e},-90" for e in range(1, 4)]
    for name, lines in (("a", a), ("b", b)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "episodes.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "a" / "summary.json").write_text(json.dumps({"trigger_episode": 4}))
    table = frames_table([tmp_path / "a", tmp_path / "b"], every=250).splitlines()
    # a plays 100 frames an episode and triggers at episode 4; b 300, no trigger, stops at 900
    assert table[2:] == [
        "| 250 | 2, 1.0, 20.0, - | - |",
        "| 500 | 5, 2.5, 50.0, 4 | 1, -90.0, -20.0, - |",
        "| 750 | 7, 3.5, 70.0, 4 | 2, -90.0, -20.0, - |",
    ]
    assert main(["--every-frames", "250", str(tmp_path / "a"), str(tmp_path / "b")]) == 0


@pytest.mark.parametrize("flag", ["--every", "--every-frames"])
@pytest.mark.parametrize("every", ["0", "-3"])
def test_every_must_be_positive(flag, every, capsys):
    with pytest.raises(SystemExit) as stop:
        main([flag, every, str(CONTROL)])
    assert stop.value.code == 2
    assert f"{flag} {every}: must be an integer >= 1" in capsys.readouterr().err


@pytest.mark.parametrize(
    "target,status,best,reached",
    [
        (250, "finished", 251.0, True),  # stopped at a target other than 300
        (300, "finished", 251.0, False),  # finished for another reason (its length)
        (None, "finished", 320.0, False),  # no target: it ran its length
        (250, "interrupted", 251.0, False),
    ],
)
def test_a_run_holds_its_last_average_only_when_it_stopped_at_its_own_target(
    target, status, best, reached, tmp_path
):
    (tmp_path / "config.yaml").write_text(yaml.safe_dump({"target_avg10": target}))
    (tmp_path / "summary.json").write_text(json.dumps({"status": status, "best_avg10": best}))
    assert _reached_target(tmp_path) is reached
