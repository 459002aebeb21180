"""best.pt chosen by noise-free scores (the worst of N episodes, stopping once it cannot win):
the kept actor scores best, training is unchanged, and best.pt never holds a fresh actor."""

import copy
import csv
import json
import math

import pytest
import torch
from conftest import TINY

from walker_rl.agent import TD3Agent
from walker_rl.checkpoint import load_checkpoint
from walker_rl.compose import compose_train_config
from walker_rl.config import CheckpointConfig
from walker_rl.envs import make_env
from walker_rl.evaluation import actor_from_checkpoint, run_episodes
from walker_rl.networks import make_actor, xavier_reinit_
from walker_rl.rng import seed_everything
from walker_rl.selection import SELECTION_COLUMNS, SELECTION_SEED, BestActorSelector
from walker_rl.training import train

RUN = [*TINY, "total_frames=600", "frames_per_batch=1"]
EPISODES = 3  # selection episodes per score in these tests


def read_csv(path):
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def without_timing(rows):
    return [{k: v for k, v in r.items() if k not in ("wall_time", "rss_mb")} for r in rows]


def full_returns(actor, episodes=EPISODES):
    """The returns of every selection episode, none skipped."""
    results, _ = run_episodes(actor, "normal", [SELECTION_SEED + i for i in range(episodes)])
    return [r.episode_return for r in results]


def expected_decision(returns, best_score):
    """What the selector should do given an actor's returns on the selection seeds."""
    played = []
    for value in returns:
        played.append(value)
        if best_score is not None and value <= best_score:
            break
    score = min(played)
    kept = best_score is None or score > best_score
    return {"score": score, "mean_return": sum(played) / len(played), "played": len(played)}, kept


def xavier_actor(seed):
    """A freshly drawn Xavier actor; the seeds used here give ones that fall within 100 steps."""
    torch.manual_seed(seed)
    return xavier_reinit_(make_actor(24, 4, [32, 32]))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("selection")
    for episodes in (0, EPISODES):
        cfg = compose_train_config([*RUN, f"checkpoint.best_eval_episodes={episodes}"])
        train(cfg, root / str(episodes))
    return root / "0", root / str(EPISODES)


def test_policy_checkpoints_are_on_by_default():
    assert CheckpointConfig().best_eval_episodes == 5
    assert compose_train_config([]).checkpoint.best_eval_episodes == 5


def test_scoring_candidates_leaves_training_as_it_was(runs):
    plain, scored = runs
    rows = read_csv(scored / "episodes.csv")
    assert len(rows) >= 3
    assert without_timing(rows) == without_timing(read_csv(plain / "episodes.csv"))
    assert not (plain / "evaluations.csv").exists()


def test_each_new_best_average_is_scored_and_best_pt_holds_the_best_score(runs):
    _, scored = runs
    rows = read_csv(scored / "episodes.csv")
    new_bests, best = [], None
    for row in rows:
        if best is None or float(row["avg10"]) > best:
            best = float(row["avg10"])
            new_bests.append(row["episode"])
    scores = read_csv(scored / "evaluations.csv")
    assert tuple(scores[0]) == SELECTION_COLUMNS
    assert [s["episode"] for s in scores] == new_bests
    best_score = None
    for s in scores:  # kept exactly when it beats every earlier score
        score, played = float(s["score"]), int(s["played"])
        better = best_score is None or score > best_score
        assert s["kept"] == ("1" if better else "0")
        assert score <= float(s["mean_return"]) + 1e-3  # the worst is never above the mean
        assert 1 <= played <= EPISODES
        if better:
            assert played == EPISODES  # only a stop at a losing episode plays fewer
        elif played < EPISODES:
            assert score <= best_score  # stopped at the first episode that could not win
        best_score = score if better else best_score
    kept = [s for s in scores if s["kept"] == "1"]
    summary = json.loads((scored / "summary.json").read_text())
    assert summary["best_episode"] == int(kept[-1]["episode"])
    assert summary["best_score"] == pytest.approx(float(kept[-1]["score"]), abs=1e-3)

    state = load_checkpoint(scored / "checkpoints" / "best.pt")
    assert state["summary"]["episodes"] == summary["best_episode"]
    replayed = full_returns(actor_from_checkpoint(state))
    assert min(replayed) == pytest.approx(summary["best_score"], abs=1e-3)
    assert sum(replayed) / EPISODES == pytest.approx(float(kept[-1]["mean_return"]), abs=1e-3)


def test_the_score_is_the_worst_return_and_scoring_stops_once_it_cannot_win(tmp_path):
    seeds = [5, 10, 5, 15, 9, 15]  # each falls in under 100 steps on the selection seeds
    actors = {seed: xavier_actor(seed) for seed in set(seeds)}
    returns = {seed: full_returns(actor) for seed, actor in actors.items()}
    selector = BestActorSelector("normal", EPISODES, log_path=tmp_path / "evaluations.csv")
    expected, decisions, best_score = [], [], None
    for i, seed in enumerate(seeds, start=1):
        row, kept = expected_decision(returns[seed], best_score)
        expected.append({**row, "kept": kept})
        best_score = row["score"] if kept else best_score
        decisions.append(selector.keep(actors[seed], episode=i, frames=10 * i, avg10=-float(i)))
        assert selector.best_score == pytest.approx(best_score, abs=1e-6)
    selector.close()
    rows = read_csv(tmp_path / "evaluations.csv")
    assert decisions == [e["kept"] for e in expected]
    for row, want in zip(rows, expected, strict=True):
        assert int(row["played"]) == want["played"]
        assert float(row["score"]) == pytest.approx(want["score"], abs=1e-3)
        assert float(row["mean_return"]) == pytest.approx(want["mean_return"], abs=1e-3)
        assert row["kept"] == ("1" if want["kept"] else "0")
        assert float(row["seconds"]) > 0
    assert [r["episode"] for r in rows] == [str(i) for i in range(1, len(seeds) + 1)]
    # the sequence covers a first keep, a later better one, early stops and full refusals
    assert decisions[0] and any(decisions[1:]) and not all(decisions)
    assert any(e["played"] < EPISODES and not e["kept"] for e in expected)
    assert any(e["played"] == EPISODES and not e["kept"] for e in expected)


def test_scoring_stops_at_the_first_episode_that_cannot_beat_the_best(tmp_path):
    """A resumed selector with best_score b: an actor whose 2nd return is <= b plays 2."""
    pool = [xavier_actor(seed) for seed in (10, 11, 8)]
    actor, first, second = next(
        (a, r[0], r[1]) for a in pool for r in [full_returns(a)] if r[0] > r[1]
    )
    best = (first + second) / 2
    selector = BestActorSelector("normal", EPISODES, tmp_path / "evaluations.csv", best)
    assert not selector.keep(actor, episode=7, frames=700, avg10=-90.0)
    selector.close()
    (row,) = read_csv(tmp_path / "evaluations.csv")
    assert int(row["played"]) == 2 and row["kept"] == "0"
    assert float(row["score"]) == pytest.approx(second, abs=1e-3)
    assert float(row["mean_return"]) == pytest.approx(best, abs=1e-3)
    assert selector.best_score == best  # unchanged


def test_a_collapsed_actor_is_refused_after_a_better_one_was_kept(tmp_path):
    walker = xavier_actor(14)  # the best scorer among the quickly falling actors
    collapsed = copy.deepcopy(walker)
    torch.manual_seed(2)
    xavier_reinit_(collapsed)  # what a fresh draw of the same actor does
    walker_score, collapsed_returns = min(full_returns(walker)), full_returns(collapsed, 1)
    assert collapsed_returns[0] < walker_score  # the precondition: the fresh one is worse
    selector = BestActorSelector("normal", EPISODES, log_path=tmp_path / "evaluations.csv")
    assert selector.keep(walker, episode=1, frames=100, avg10=-95.0)
    assert not selector.keep(collapsed, episode=2, frames=200, avg10=-94.0)
    selector.close()
    kept_row, refused_row = read_csv(tmp_path / "evaluations.csv")
    assert kept_row["kept"] == "1" and int(kept_row["played"]) == EPISODES
    assert refused_row["kept"] == "0" and int(refused_row["played"]) == 1  # it cannot win
    assert float(refused_row["score"]) == pytest.approx(collapsed_returns[0], abs=1e-3)
    assert selector.best_score == pytest.approx(walker_score, abs=1e-3)


def test_no_scoring_keeps_every_new_best_average(tmp_path):
    selector = BestActorSelector("normal", 0, log_path=tmp_path / "evaluations.csv")
    assert selector.keep(xavier_actor(5), episode=1, frames=50, avg10=-100.0)
    assert selector.keep(xavier_actor(2), episode=2, frames=90, avg10=-90.0)
    selector.close()
    assert selector.best_score is None and not (tmp_path / "evaluations.csv").exists()


RANDOM_INIT = [
    *RUN,
    "agent.random_init_episodes=3",
    "checkpoint.best_eval_episodes=1",
    "total_episodes=1",
    "total_frames=5000",
    "agent.learning_starts=2000",  # no update before episode 1 ends (it has at most 1600 steps)
]


@pytest.fixture(scope="module")
def random_init_run(tmp_path_factory):
    """One episode of a run that re-draws the actor after each of its first 3 episodes."""
    run_dir = tmp_path_factory.mktemp("random_init")
    train(compose_train_config(RANDOM_INIT), run_dir)
    return run_dir


def test_best_pt_holds_the_actor_that_played_not_a_fresh_draw(random_init_run):
    best = load_checkpoint(random_init_run / "checkpoints" / "best.pt")
    last = load_checkpoint(random_init_run / "checkpoints" / "last.pt")
    # both written after episode 1: best.pt at its new best average, last.pt at the end,
    # after the actor was re-drawn for episode 2
    assert best["summary"]["episodes"] == last["summary"]["episodes"] == 1
    assert best["progress"]["frames"] == last["progress"]["frames"]
    actor_keys = [k for k in best["agent"]["loss"] if k.startswith("actor_network_params.")]
    differs = {
        k for k, v in best["agent"]["loss"].items() if not torch.equal(v, last["agent"]["loss"][k])
    }
    # only the online actor's weights differ (Xavier biases are zero in both)
    assert differs and differs <= set(actor_keys)

    # episode 1 ended before the first update, so the actor that played it is the first draw
    assert best["agent"]["num_updates"] == 0
    cfg = compose_train_config(RANDOM_INIT)
    seed_everything(cfg.seed)
    env = make_env("normal", seed=cfg.seed, min_reward=cfg.env.min_reward)
    first_draw = xavier_reinit_(TD3Agent(24, env.action_spec, cfg.agent).actor)
    played = actor_from_checkpoint(best).state_dict()
    assert all(torch.equal(v, played[k]) for k, v in first_draw.state_dict().items())

    (row,) = read_csv(random_init_run / "evaluations.csv")
    assert row["kept"] == "1" and row["episode"] == "1"
    replayed = full_returns(actor_from_checkpoint(best), 1)[0]
    assert replayed == pytest.approx(float(row["score"]), abs=1e-3)
    fresh = full_returns(actor_from_checkpoint(last), 1)[0]
    assert not math.isclose(fresh, replayed, abs_tol=1e-3)
