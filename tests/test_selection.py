"""best.pt chosen by rounds of noise-free episodes between each candidate and best.pt's actor
(fresh episodes every round; the candidate's worst return has to beat the median of the
incumbent's worst returns over the rounds it played): training is unchanged, the decisions
follow the returns, a resumed selector plays the same rounds, and best.pt never holds a fresh
actor."""

import copy
import csv
import json
import math
import statistics

import pytest
import torch
from conftest import TINY, resume_train, run_train, whole_and_resumed

from walker_rl.agent import TD3Agent
from walker_rl.checkpoint import load_checkpoint, save_checkpoint
from walker_rl.compose import compose_train_config
from walker_rl.config import CheckpointConfig, ConfigError
from walker_rl.envs import make_env
from walker_rl.evaluation import actor_from_checkpoint, run_episodes
from walker_rl.networks import make_actor, xavier_reinit_
from walker_rl.rng import seed_everything
from walker_rl.selection import (
    SELECTION_COLUMNS,
    SELECTION_SEED,
    BestActorSelector,
    selection_seeds,
)
from walker_rl.training import train

# the default's walking cap needs scoring rounds; off, so runs with and without them compare
# float32 products and 0.18 noise before the trigger: the seeds below were picked for what
# their runs do, which the default's auto (on a CPU with bfloat16 instructions) and its 0.3
# noise until the trigger would change
PICKED_TRAJECTORIES = ["agent.hidden_matmul_dtype=float32", "schedule.sigma_a.before_trigger=null"]
RUN = [
    *TINY,
    "total_frames=600",
    "frames_per_batch=1",
    "schedule.walking_lr=null",
    "agent.candidate_average_frames=0",  # the online actor is scored; the average's test sets it
    *PICKED_TRAJECTORIES,
]
EPISODES = 3  # selection episodes per score in these tests


def read_csv(path):
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def without_timing(rows):
    return [{k: v for k, v in r.items() if k not in ("wall_time", "rss_mb")} for r in rows]


def full_returns(actor, round_index=0, episodes=EPISODES):
    """The returns of every episode of a selection round, none skipped."""
    results, _ = run_episodes(actor, "normal", selection_seeds(round_index, episodes))
    return [r.episode_return for r in results]


def expected_round(candidate, bar):
    """What a round should log given the candidate's returns on its episodes and the bar
    (the median of the incumbent's worst returns; None when there is no best.pt yet)."""
    played = []
    for value in candidate:
        played.append(value)
        if bar is not None and value <= bar:
            break
    score = min(played)
    kept = bar is None or score > bar
    return {"score": score, "mean_return": sum(played) / len(played), "played": len(played)}, kept


def xavier_actor(seed):
    """A freshly drawn Xavier actor; the seeds used here give ones that fall within 100 steps."""
    torch.manual_seed(seed)
    return xavier_reinit_(make_actor(24, 4, [32, 32]))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("selection")
    for episodes in (0, EPISODES):
        # seed 6: a new best average in each of its first four episodes, so four rounds
        cfg = compose_train_config([*RUN, "seed=6", f"checkpoint.best_eval_episodes={episodes}"])
        train(cfg, root / str(episodes))
    return root / "0", root / str(EPISODES)


def test_policy_checkpoints_are_on_by_default():
    assert CheckpointConfig().best_eval_episodes == 10
    assert compose_train_config([]).checkpoint.best_eval_episodes == 10


@pytest.mark.parametrize("episodes", [-1, 1001])
def test_a_scoring_size_out_of_range_is_refused(episodes):
    with pytest.raises(ConfigError, match=f"checkpoint.best_eval_episodes={episodes}: must be"):
        CheckpointConfig(best_eval_episodes=episodes)


def test_every_round_plays_episodes_of_its_own():
    rounds = [selection_seeds(r, 1000) for r in range(3)]
    assert len(set().union(*rounds)) == 3000
    assert selection_seeds(2, 3) == [SELECTION_SEED + 2000 + i for i in range(3)]
    assert min(rounds[0]) > 1000 + 1000  # above eval.py's default episodes (1000 + i)


def test_scoring_candidates_leaves_training_as_it_was(runs):
    plain, scored = runs
    rows = read_csv(scored / "episodes.csv")
    assert len(rows) >= 3
    assert without_timing(rows) == without_timing(read_csv(plain / "episodes.csv"))
    assert not (plain / "evaluations.csv").exists()


def test_kept_candidates_are_every_scored_actor_and_leave_training_as_it_was(runs, tmp_path):
    cfg = compose_train_config(
        [
            *RUN,
            "seed=6",
            f"checkpoint.best_eval_episodes={EPISODES}",
            "checkpoint.keep_candidates=true",
        ]
    )
    train(cfg, tmp_path)
    _, scored = runs
    assert without_timing(read_csv(tmp_path / "episodes.csv")) == without_timing(
        read_csv(scored / "episodes.csv")
    )
    rounds = read_csv(tmp_path / "evaluations.csv")
    candidates = tmp_path / "checkpoints" / "candidates"
    assert sorted(path.name for path in candidates.iterdir()) == sorted(
        f"episode_{row['episode']}.pt" for row in rounds
    )
    for row in rounds:  # each file holds the actor its round scored
        actor = actor_from_checkpoint(load_checkpoint(candidates / f"episode_{row['episode']}.pt"))
        returns = full_returns(actor, int(row["round"]))
        assert min(returns[: int(row["played"])]) == pytest.approx(float(row["score"]), abs=1e-3)
    newest_kept = max(int(row["episode"]) for row in rounds if row["kept"] == "1")
    best = load_checkpoint(tmp_path / "checkpoints" / "best.pt")
    assert best["summary"]["best_episode"] == newest_kept
    kept = load_checkpoint(candidates / f"episode_{newest_kept}.pt")
    assert torch.equal(flat(kept["agent"]), flat(best["agent"]))
    assert not (scored / "checkpoints" / "candidates").exists()  # off by default


def test_with_a_candidate_average_best_pt_holds_the_average_it_scored(runs, tmp_path):
    cfg = compose_train_config(
        [
            *RUN,
            "seed=6",
            f"checkpoint.best_eval_episodes={EPISODES}",
            "checkpoint.keep_candidates=true",
            "agent.candidate_average_frames=200",
        ]
    )
    train(cfg, tmp_path)
    _, scored = runs
    assert without_timing(read_csv(tmp_path / "episodes.csv")) == without_timing(
        read_csv(scored / "episodes.csv")
    )  # training is the same: only what is scored changes
    rounds = read_csv(tmp_path / "evaluations.csv")
    assert [r["score"] for r in rounds] != [
        r["score"] for r in read_csv(scored / "evaluations.csv")
    ]
    candidates = tmp_path / "checkpoints" / "candidates"
    for row in rounds:  # each file holds the average its round scored, not the online actor
        state = load_checkpoint(candidates / f"episode_{row['episode']}.pt")
        actor = actor_from_checkpoint(state)
        assert actor.state_dict().keys() == state["scored_actor"].keys()
        assert all(torch.equal(v, state["scored_actor"][k]) for k, v in actor.state_dict().items())
        online = state["agent"]["loss"]["actor_network_params.module.0.0.weight"]
        assert not torch.equal(state["scored_actor"]["module.0.0.weight"], online)
        returns = full_returns(actor, int(row["round"]))
        assert min(returns[: int(row["played"])]) == pytest.approx(float(row["score"]), abs=1e-3)
    best = load_checkpoint(tmp_path / "checkpoints" / "best.pt")
    assert "scored_actor" in best
    assert "scored_actor" not in load_checkpoint(tmp_path / "checkpoints" / "last.pt")


def flat(agent_state: dict) -> torch.Tensor:
    return torch.cat([value.flatten().float() for value in agent_state["loss"].values()])


def test_each_new_best_average_plays_a_round_against_best_pt(runs):
    _, scored = runs
    rows = read_csv(scored / "episodes.csv")
    new_bests, best = [], None
    for row in rows:
        if best is None or float(row["avg10"]) > best:
            best = float(row["avg10"])
            new_bests.append(row["episode"])
    rounds = read_csv(scored / "evaluations.csv")
    assert tuple(rounds[0]) == SELECTION_COLUMNS
    assert [r["episode"] for r in rounds] == new_bests
    assert [int(r["round"]) for r in rounds] == list(range(len(rounds)))
    assert len(rounds) >= 3 and rounds[0]["incumbent_score"] == ""  # no best.pt yet
    worst = [float(rounds[0]["score"])]  # the incumbent's worst return in each round it played
    for r in rounds[1:]:
        score, played, bar = float(r["score"]), int(r["played"]), float(r["bar"])
        worst.append(float(r["incumbent_score"]))
        assert int(r["incumbent_rounds"]) == len(worst)
        assert bar == pytest.approx(statistics.median(worst), abs=1e-3)
        assert r["kept"] == ("1" if score > bar else "0")
        assert score <= float(r["mean_return"]) + 1e-3  # the worst is never above the mean
        assert 1 <= played <= EPISODES and 0 <= int(r["falls"]) <= played
        if played < EPISODES:
            assert score <= bar  # stopped at the first episode that could not win
        assert worst[-1] <= float(r["incumbent_mean_return"]) + 1e-3
        assert 0 <= int(r["incumbent_falls"]) <= EPISODES
        if r["kept"] == "1":
            worst = [score]
    kept = [r for r in rounds if r["kept"] == "1"]
    summary = json.loads((scored / "summary.json").read_text())
    assert summary["best_episode"] == int(kept[-1]["episode"])
    assert summary["best_score"] == pytest.approx(float(kept[-1]["score"]), abs=1e-3)

    # best.pt holds the last kept actor: it replays its winning round and every later round,
    # where it played as the incumbent
    state = load_checkpoint(scored / "checkpoints" / "best.pt")
    assert state["summary"]["episodes"] == summary["best_episode"]
    actor = actor_from_checkpoint(state)
    won = int(kept[-1]["round"])
    assert min(full_returns(actor, won)) == pytest.approx(summary["best_score"], abs=1e-3)
    for r in rounds[won + 1 :]:
        replayed = full_returns(actor, int(r["round"]))
        assert min(replayed) == pytest.approx(float(r["incumbent_score"]), abs=1e-3)
        assert sum(replayed) / EPISODES == pytest.approx(
            float(r["incumbent_mean_return"]), abs=1e-3
        )


def test_a_round_keeps_a_worst_return_above_the_incumbent_s_median_worst(tmp_path):
    seeds = [5, 10, 5, 15, 9, 15, 14, 2]  # each falls in under 100 steps
    actors = {seed: xavier_actor(seed) for seed in set(seeds)}
    selector = BestActorSelector("normal", EPISODES, log_path=tmp_path / "evaluations.csv")
    expected, decisions, incumbent, worst = [], [], None, []
    for i, seed in enumerate(seeds):
        candidate = full_returns(actors[seed], i)
        held = None if incumbent is None else full_returns(actors[incumbent], i)
        if held is not None:
            worst.append(min(held))
        row, kept = expected_round(candidate, None if held is None else statistics.median(worst))
        expected.append({**row, "kept": kept, "incumbent": held})
        if kept:
            incumbent, worst = seed, [row["score"]]
        decisions.append(selector.keep(actors[seed], episode=i + 1, frames=10 * i, avg10=-i))
    selector.close()
    rows = read_csv(tmp_path / "evaluations.csv")
    assert decisions == [e["kept"] for e in expected]
    for i, (row, want) in enumerate(zip(rows, expected, strict=True)):
        assert int(row["round"]) == i
        assert int(row["played"]) == want["played"]
        assert float(row["score"]) == pytest.approx(want["score"], abs=1e-3)
        assert float(row["mean_return"]) == pytest.approx(want["mean_return"], abs=1e-3)
        if want["incumbent"] is not None:
            assert float(row["incumbent_score"]) == pytest.approx(min(want["incumbent"]), 1e-3)
        assert row["kept"] == ("1" if want["kept"] else "0")
        assert float(row["seconds"]) > 0
    # the sequence covers a first keep, later replacements, early stops and full refusals,
    # and an incumbent that played more than one round
    assert decisions[0] and any(decisions[1:]) and not all(decisions)
    assert max(int(row["incumbent_rounds"] or 0) for row in rows) >= 3
    assert any(e["played"] < EPISODES and not e["kept"] for e in expected)
    # the selector's incumbent is the last kept actor, as a copy
    last_kept = actors[[s for s, d in zip(seeds, decisions, strict=True) if d][-1]]
    held = selector.incumbent.state_dict()
    assert all(torch.equal(v, held[k]) for k, v in last_kept.state_dict().items())
    assert selector.incumbent is not last_kept


@pytest.fixture(scope="module")
def pool():
    """Fourteen Xavier actors and their worst return in each of rounds 0-3."""
    actors = {seed: xavier_actor(seed) for seed in range(2, 16)}
    worst = {seed: [min(full_returns(a, r)) for r in range(4)] for seed, a in actors.items()}
    return actors, worst


def test_a_lucky_best_pt_is_replaced_by_a_candidate_that_beats_it_on_fresh_episodes(pool, tmp_path):
    """The case a score kept from one fixed set of episodes gets wrong: the incumbent's
    round-0 score is above the candidate's round-1 score, yet the incumbent does worse on
    round 1's own episodes, enough to bring the median of its two rounds below the candidate."""
    actors, worst = pool
    lucky, steady = next(
        (a, b)
        for a in actors
        for b in actors
        if worst[a][0] > worst[b][1] > statistics.median(worst[a][:2])
    )
    selector = BestActorSelector("normal", EPISODES, log_path=tmp_path / "evaluations.csv")
    assert selector.keep(actors[lucky], episode=1, frames=100, avg10=-95.0)
    assert selector.keep(actors[steady], episode=2, frames=200, avg10=-94.0)
    selector.close()
    assert selector.best_score == pytest.approx(worst[steady][1], abs=1e-3)


def test_one_bad_round_does_not_hand_best_pt_to_a_candidate_below_the_incumbent_s_median(
    pool, tmp_path
):
    """The incumbent keeps best.pt through two rounds, then in round 3 does worse than the
    candidate, which is still below the median of the incumbent's rounds: it stays."""
    actors, worst = pool
    incumbent, loser, candidate = next(
        (a, b, c)
        for a in actors
        for b in actors
        for c in actors
        if len({a, b, c}) == 3
        and worst[b][1] <= statistics.median(worst[a][:2])
        and worst[b][2] <= statistics.median(worst[a][:3])
        and worst[a][3] < worst[c][3] <= statistics.median(worst[a])
    )
    selector = BestActorSelector("normal", EPISODES, log_path=tmp_path / "evaluations.csv")
    assert selector.keep(actors[incumbent], episode=1, frames=100, avg10=-95.0)
    assert not selector.keep(actors[loser], episode=2, frames=200, avg10=-94.0)
    assert not selector.keep(actors[loser], episode=3, frames=300, avg10=-93.0)
    assert not selector.keep(actors[candidate], episode=4, frames=400, avg10=-92.0)
    selector.close()
    last = read_csv(tmp_path / "evaluations.csv")[-1]
    assert float(last["score"]) > float(last["incumbent_score"])  # it won this round's episodes
    assert float(last["bar"]) == pytest.approx(statistics.median(worst[incumbent]), abs=1e-3)
    assert last["incumbent_rounds"] == "4"
    assert selector.best_score == pytest.approx(worst[incumbent][0], abs=1e-3)


def test_a_collapsed_actor_is_refused_after_a_better_one_was_kept(tmp_path):
    walker = xavier_actor(14)  # the best scorer among the quickly falling actors
    collapsed = copy.deepcopy(walker)
    torch.manual_seed(2)
    xavier_reinit_(collapsed)  # what a fresh draw of the same actor does
    walker_returns, collapsed_returns = full_returns(walker, 1), full_returns(collapsed, 1)
    assert collapsed_returns[0] < min(walker_returns)  # the precondition: the fresh one is worse
    selector = BestActorSelector("normal", EPISODES, log_path=tmp_path / "evaluations.csv")
    assert selector.keep(walker, episode=1, frames=100, avg10=-95.0)
    assert not selector.keep(collapsed, episode=2, frames=200, avg10=-94.0)
    selector.close()
    kept_row, refused_row = read_csv(tmp_path / "evaluations.csv")
    assert kept_row["kept"] == "1" and int(kept_row["played"]) == EPISODES
    assert refused_row["kept"] == "0" and int(refused_row["played"]) == 1  # it cannot win
    assert float(refused_row["score"]) == pytest.approx(collapsed_returns[0], abs=1e-3)
    assert float(refused_row["incumbent_score"]) == pytest.approx(min(walker_returns), 1e-3)
    assert selector.best_score == pytest.approx(float(kept_row["score"]), abs=1e-3)


def test_a_restored_selector_plays_the_rounds_the_first_one_would(tmp_path):
    actors = [xavier_actor(seed) for seed in (5, 14, 10, 2, 9)]
    whole = BestActorSelector("normal", EPISODES, tmp_path / "whole.csv")
    for i, actor in enumerate(actors):
        whole.keep(actor, episode=i + 1, frames=i, avg10=-i)
    first = BestActorSelector("normal", EPISODES, tmp_path / "split.csv")
    for i, actor in enumerate(actors[:2]):
        first.keep(actor, episode=i + 1, frames=i, avg10=-i)
    first.close()
    state = copy.deepcopy(first.state_dict())
    resumed = BestActorSelector("normal", EPISODES, tmp_path / "split.csv")
    resumed.load_state_dict(state, like=xavier_actor(3))
    for i, actor in enumerate(actors[2:], start=2):
        resumed.keep(actor, episode=i + 1, frames=i, avg10=-i)
    whole.close()
    resumed.close()
    untimed = [
        {k: v for k, v in r.items() if k != "seconds"} for r in read_csv(tmp_path / "whole.csv")
    ]
    assert untimed == [
        {k: v for k, v in r.items() if k != "seconds"} for r in read_csv(tmp_path / "split.csv")
    ]
    assert resumed.rounds == whole.rounds == len(actors)
    assert resumed.incumbent_worst == whole.incumbent_worst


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
    replayed = full_returns(actor_from_checkpoint(best), 0, 1)[0]
    assert replayed == pytest.approx(float(row["score"]), abs=1e-3)
    fresh = full_returns(actor_from_checkpoint(last), 0, 1)[0]
    assert not math.isclose(fresh, replayed, abs_tol=1e-3)


RESUMED = [
    *TINY,
    "frames_per_batch=1",
    "total_frames=5000",
    "seed=6",  # new best averages before and after the resume, so rounds on both sides
    "checkpoint.save_buffer=true",
    *PICKED_TRAJECTORIES,
]


def test_a_resumed_run_plays_the_same_rounds_and_keeps_the_same_best_pt(tmp_path):
    whole, split = whole_and_resumed(*RESUMED, "checkpoint.best_eval_episodes=2", tmp_path=tmp_path)
    rows = read_csv(split / "evaluations.csv")
    assert {r["episode"] for r in rows} & {"1", "2"} and {r["episode"] for r in rows} - {"1", "2"}
    assert [r["round"] for r in rows] == [str(i) for i in range(len(rows))]
    untimed = [{k: v for k, v in r.items() if k != "seconds"} for r in rows]
    assert untimed == [
        {k: v for k, v in r.items() if k != "seconds"} for r in read_csv(whole / "evaluations.csv")
    ]
    a, b = (load_checkpoint(run / "checkpoints" / "best.pt") for run in (whole, split))
    assert a["selection"]["rounds"] == b["selection"]["rounds"]
    for key, value in a["selection"]["incumbent"].items():
        assert torch.equal(value, b["selection"]["incumbent"][key])


def test_a_checkpoint_without_rounds_resumes_against_best_pt(tmp_path):
    """A last.pt written before rounds were recorded: best.pt's actor is the incumbent."""
    run_train(*RESUMED, "total_episodes=2", "checkpoint.best_eval_episodes=2", run_dir=tmp_path)
    last = tmp_path / "checkpoints" / "last.pt"
    state = load_checkpoint(last)
    del state["selection"]
    save_checkpoint(last, state)
    best_before = actor_from_checkpoint(load_checkpoint(tmp_path / "checkpoints" / "best.pt"))
    result = resume_train(tmp_path, "total_episodes=4")
    assert result.returncode == 0, result.stderr
    after = [r for r in read_csv(tmp_path / "evaluations.csv") if int(r["episode"]) > 2]
    assert after and after[0]["round"] == "0"  # the count restarts
    held = full_returns(best_before, 0, 2)
    assert float(after[0]["incumbent_score"]) == pytest.approx(min(held), abs=1e-3)
