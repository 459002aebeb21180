"""The median bar replayed on rounds that the older rule scored: the decisions it can work out
from the log, and where the log stops telling."""

import pytest

from walker_rl.rounds_replay import Replay, main, replay_rounds

FIRST = {"score": "-90", "played": "3", "incumbent_score": "", "kept": "1"}


def row(score, played, incumbent, kept):
    return {
        "score": str(score),
        "played": str(played),
        "incumbent_score": str(incumbent),
        "kept": "1" if kept else "0",
    }


@pytest.mark.parametrize(
    ("rows", "expected"),
    [
        # a full round above the median of [-90, -95]: kept by both rules
        ([FIRST, row(-80, 3, -95, True)], Replay(2, "same")),
        # stopped early at -75 <= this round's -70, but above the median of [-90, -70]: the
        # candidate's other episodes, never played, would decide
        ([FIRST, row(-75, 1, -70, False)], Replay(2, "unknown", 1)),
        # beats this round's -100 but not the median of [-90, -100] = -95
        ([FIRST, row(-97, 3, -100, True)], Replay(2, "differs", 1)),
        # stopped early at -120 <= -100, and -120 <= the median -95: refused by both
        ([FIRST, row(-120, 1, -100, False), row(-85, 3, -92, True)], Replay(3, "same")),
        # the incumbent's record resets when a candidate is kept: its round is the median's
        ([FIRST, row(-50, 3, -95, True), row(-60, 3, -70, True)], Replay(3, "differs", 2)),
    ],
)
def test_replay_decides_what_the_log_determines(rows, expected):
    assert replay_rounds(rows) == expected


def test_the_committed_runs_replay_as_docs_results_says(capsys):
    """docs/results.md: seed 2's best.pt of the older rule is the median bar's too; seed 3's
    first differs at round 4, where the median bar kept the candidate."""
    assert main([f"results/walker_utd4_b100c/seed{seed}" for seed in (2, 3)]) == 0
    seed2, seed3 = capsys.readouterr().out.splitlines()
    assert "the same decision in all 51 rounds" in seed2
    assert "round 4 of 18 would be decided otherwise" in seed3


def test_a_path_without_rounds_is_a_one_line_error(tmp_path, capsys):
    assert main([str(tmp_path)]) == 2
    assert capsys.readouterr().err == f"error: no evaluations.csv in {tmp_path}\n"
