"""PrioritizedFadeSampler: exact draws, priorities through update_priority, saved and resumed."""

import copy
import json
import math
import pickle

import pytest
import torch
from conftest import TINY
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from walker_rl.checkpoint import load_checkpoint
from walker_rl.compose import compose_train_config
from walker_rl.replay import (
    FadeSampler,
    PrioritizedFadeSampler,
    is_prioritized,
    make_replay_buffer,
)
from walker_rl.resume import resume_run
from walker_rl.training import train

CAPACITY = 50
DRAWS = 40_000
FADES = [None, 7.0]
FADE_IDS = ["lap", "fade_lap"]


def prioritized_buffer(fade, alpha=1.0, floor=1.0, capacity=CAPACITY):
    sampler = "lap" if fade is None else "fade_lap"
    return make_replay_buffer(
        capacity, sampler, 7.0 if fade is None else fade, priority_alpha=alpha, priority_floor=floor
    )


def write(buffer, start, count, chunk=10):
    """Items ``start..start+count-1`` in batches of ``chunk``, as a collector would write them."""
    for first in range(start, start + count, chunk):
        size = min(chunk, start + count - first)
        buffer.extend(TensorDict({"i": torch.arange(first, first + size)}, batch_size=[size]))


def filled(fade, wrapped, alpha=1.0):
    """A buffer with TD-error priorities set through ``update_priority``, some items left new.

    Before the wrap: 30 items, the 25 oldest given priorities. After: 60 items written, all 50
    slots given priorities, then 20 more written over slots 10..29 (those get the bound).
    """
    torch.manual_seed(0)
    buffer = prioritized_buffer(fade, alpha=alpha)
    if wrapped:
        write(buffer, 0, 60)
        slots = torch.arange(CAPACITY)
    else:
        write(buffer, 0, 30)
        slots = torch.arange(25)
    td_errors = 3 * torch.randn(slots.numel())  # signed, some below the floor of 1
    buffer.update_priority(slots, td_errors)
    if wrapped:
        write(buffer, 60, 20)
    return buffer


def chi_square(counts, probabilities):
    """Pearson's statistic and its degrees of freedom; cells expecting < 5 draws pooled.

    Draws of an item the distribution gives probability 0 make the statistic infinite.
    """
    expected = probabilities * counts.sum()
    if counts[probabilities == 0].sum() > 0:
        return math.inf, 0
    small = (expected > 0) & (expected < 5)
    observed_cells = torch.cat([counts[expected >= 5], counts[small].sum().reshape(1)])
    expected_cells = torch.cat([expected[expected >= 5], expected[small].sum().reshape(1)])
    keep = expected_cells > 0
    observed_cells, expected_cells = observed_cells[keep], expected_cells[keep]
    statistic = float(((observed_cells - expected_cells) ** 2 / expected_cells).sum())
    return statistic, int(keep.sum()) - 1


def chi_square_limit(dof, z=4.75):
    """Wilson-Hilferty quantile of chi-square(dof): exceeded with probability about 1e-6."""
    k = 2 / (9 * dof)
    return dof * (1 - k + z * math.sqrt(k)) ** 3


def slot_counts(buffer, draws=DRAWS):
    torch.manual_seed(1)
    index = buffer.sample(draws)["index"]
    return torch.bincount(index, minlength=CAPACITY).double()


def fade_only(sampler, n):
    """The slot distribution of FadeSampler's weights alone (priorities ignored)."""
    ranks = torch.arange(1, n + 1)
    slots = sampler._storage_index(ranks, n, CAPACITY)
    p = torch.zeros(CAPACITY, dtype=torch.float64)
    p[slots] = FadeSampler(sampler.fade).age_rank_probabilities(n) if sampler.fade else 1.0 / n
    return p


def priorities_only(sampler, n):
    """The slot distribution of the priorities alone (fade ignored)."""
    ranks = torch.arange(1, n + 1)
    slots = sampler._storage_index(ranks, n, CAPACITY)
    p = torch.zeros(CAPACITY, dtype=torch.float64)
    p[slots] = sampler.priority[slots].double()
    return p / p.sum()


@pytest.mark.parametrize("wrapped", [False, True], ids=["before-wrap", "after-wrap"])
@pytest.mark.parametrize("fade", FADES, ids=FADE_IDS)
def test_draws_follow_probabilities_exactly(fade, wrapped):
    buffer = filled(fade, wrapped)
    sampler, n = buffer.sampler, len(buffer)
    assert n == (CAPACITY if wrapped else 30)
    counts = slot_counts(buffer)
    limit = chi_square_limit(n - 1)
    statistic, dof = chi_square(counts, sampler.probabilities(n))
    assert statistic < chi_square_limit(dof), (statistic, dof)

    # the same test refuses distributions that leave out a part of the weights
    wrong = {
        "uniform": torch.where(sampler.probabilities(n) > 0, 1.0 / n, 0.0).double(),
        "without priorities": fade_only(sampler, n),
    }
    if fade is not None:
        wrong["without fade"] = priorities_only(sampler, n)
        off_by_one = copy.deepcopy(sampler)
        off_by_one._newest -= 1  # every age rank one off
        wrong["ages off by one"] = off_by_one.probabilities(n)
    for name, reference in wrong.items():
        statistic, dof = chi_square(counts, reference)
        assert statistic > 10 * limit, f"a {name} reference passed: {statistic} (dof {dof})"


def test_probabilities_are_fade_weight_times_priority():
    buffer = filled(7.0, wrapped=True)
    sampler = buffer.sampler
    p = sampler.probabilities(CAPACITY)
    newest = 79 % CAPACITY  # item 79, the last written, sits in slot 29
    ranks = (torch.arange(CAPACITY) - newest - 1) % CAPACITY + 1  # slot 30 is the oldest
    weights = torch.tanh(7.0 * (ranks.double() / CAPACITY) ** 2) * sampler.priority.double()
    torch.testing.assert_close(p, weights / weights.sum())
    items = buffer[torch.arange(CAPACITY)]["i"]
    assert int(items[newest]) == 79 and int(items[(newest + 1) % CAPACITY]) == 30


@pytest.mark.parametrize("fade", FADES, ids=FADE_IDS)
def test_overwritten_items_get_the_bound_not_their_old_priority(fade):
    buffer = prioritized_buffer(fade, alpha=1.0)
    write(buffer, 0, CAPACITY)
    td_errors = torch.linspace(1.0, 5.0, CAPACITY)  # slot s: 1 + 4 s / 49
    buffer.update_priority(torch.arange(CAPACITY), td_errors)
    sampler = buffer.sampler
    bound = sampler._bound
    assert bound == pytest.approx(5.0)
    old = sampler.priority.clone()
    assert (old[:20] < bound).all()

    write(buffer, CAPACITY, 20)  # items 50..69 replace items 0..19
    assert torch.all(sampler.priority[:20] == bound)
    assert torch.equal(sampler.priority[20:], old[20:])
    buffer.add(TensorDict({"i": torch.tensor(70)}, []))  # a single write takes the same path
    assert sampler.priority[20] == bound
    # the newest items carry the largest priority: more likely than the oldest with the same
    # fade weight would be
    p = sampler.probabilities(CAPACITY)
    assert p[20] == p.max()


def test_a_new_item_gets_the_largest_priority_seen():
    buffer = prioritized_buffer(None, alpha=0.5)
    write(buffer, 0, 10)
    buffer.update_priority(torch.tensor([3, 4]), torch.tensor([16.0, 0.25]))
    write(buffer, 10, 1)
    sampler = buffer.sampler
    assert sampler.priority[10] == pytest.approx(4.0)  # 16 ** 0.5
    assert sampler.priority[4] == pytest.approx(1.0)  # below the floor: floor ** 0.5


def test_the_bound_is_recomputed_every_refresh_every_updates():
    sampler = PrioritizedFadeSampler(CAPACITY, fade=None, alpha=1.0, refresh_every=2)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(CAPACITY), sampler=sampler)
    write(buffer, 0, 10)
    buffer.update_priority(torch.tensor([3]), torch.tensor([10.0]))
    assert sampler._bound == 10.0
    buffer.update_priority(torch.tensor([3]), torch.tensor([2.0]))  # second: recomputed
    assert sampler._bound == 2.0
    write(buffer, 10, 1)
    assert sampler.priority[10] == 2.0
    statistic, dof = chi_square(slot_counts(buffer), sampler.probabilities(11))
    assert statistic < chi_square_limit(dof)


@pytest.mark.parametrize(
    ("alpha", "floor", "expected"),
    [
        (1.0, 1.0, [1.0, 1.0, 1.0, 2.0, 3.0]),
        (0.5, 0.25, [0.5, 0.5**0.5, 1.0, 2**0.5, 3**0.5]),
        (2.0, 1.5, [2.25, 2.25, 2.25, 4.0, 9.0]),
    ],
)
def test_errors_below_the_floor_count_as_the_floor(alpha, floor, expected):
    buffer = prioritized_buffer(None, alpha=alpha, floor=floor)
    write(buffer, 0, 5)
    buffer.update_priority(torch.arange(5), torch.tensor([0.0, -0.5, 1.0, -2.0, 3.0]))
    torch.testing.assert_close(
        buffer.sampler.priority[:5], torch.tensor(expected, dtype=torch.float32)
    )
    p = buffer.sampler.probabilities(5)
    torch.testing.assert_close(p[:5], torch.tensor(expected, dtype=torch.float64) / sum(expected))


@pytest.mark.parametrize("wrapped", [False, True], ids=["before-wrap", "after-wrap"])
@pytest.mark.parametrize("fade", FADES, ids=FADE_IDS)
def test_alpha_zero_is_fade_sampler_or_uniform(fade, wrapped):
    buffer = filled(fade, wrapped, alpha=0.0)
    sampler, n = buffer.sampler, len(buffer)
    assert torch.all(sampler.priority[:n] == 1.0)
    expected = fade_only(sampler, n)
    torch.testing.assert_close(sampler.probabilities(n), expected)
    if fade is None:
        stored = expected > 0
        assert torch.allclose(expected[stored], torch.full_like(expected[stored], 1.0 / n))
    statistic, dof = chi_square(slot_counts(buffer), expected)
    assert statistic < chi_square_limit(dof)


@pytest.mark.parametrize("fade", FADES, ids=FADE_IDS)
def test_state_dict_and_dumps_round_trip(fade, tmp_path):
    buffer = filled(fade, wrapped=True, alpha=0.4)
    buffer.sample(500)  # moves the acceptance estimate away from its start
    state = buffer.state_dict()
    buffer.dumps(tmp_path / "rb")
    torch.manual_seed(5)
    original = buffer.sample(2000)
    sampler = buffer.sampler

    for restore in ("state_dict", "loads"):
        fresh = prioritized_buffer(3.0 if fade is not None else None, alpha=2.0, floor=0.5)
        if restore == "state_dict":
            fresh.load_state_dict(state)
        else:
            fresh.loads(tmp_path / "rb")
        restored = fresh.sampler
        assert (restored.fade, restored.alpha, restored.floor) == (fade, 0.4, 1.0)
        assert torch.equal(restored.priority, sampler.priority)
        assert restored._bound == sampler._bound and restored._newest == sampler._newest
        torch.manual_seed(5)
        again = fresh.sample(2000)
        assert torch.equal(again["index"], original["index"])
        assert torch.equal(again["i"], original["i"])


def test_sampler_pickles():
    sampler = PrioritizedFadeSampler(8, fade=3.0, alpha=0.7, floor=0.5)
    sampler.extend(torch.arange(8))
    sampler.update_priority(torch.arange(8), torch.arange(8.0))
    restored = pickle.loads(pickle.dumps(sampler))
    assert (restored.fade, restored.alpha, restored.floor) == (3.0, 0.7, 0.5)
    assert torch.equal(restored.priority, sampler.priority)
    torch.testing.assert_close(restored.probabilities(8), sampler.probabilities(8))
    lap = pickle.loads(pickle.dumps(PrioritizedFadeSampler(8, fade=None)))
    assert lap.fade is None


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"alpha": -0.1}, "alpha="),
        ({"alpha": float("nan")}, "alpha="),
        ({"alpha": float("inf")}, "alpha="),
        ({"floor": 0.0}, "floor="),
        ({"floor": -1.0}, "floor="),
        ({"floor": float("nan")}, "floor="),
        ({"fade": 0.0}, "fade="),
        ({"fade": -7.0}, "fade="),
        ({"fade": float("inf")}, "fade="),
    ],
)
def test_bad_arguments_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PrioritizedFadeSampler(10, **kwargs)


def test_make_replay_buffer_builds_the_prioritized_samplers():
    lap = make_replay_buffer(10, "lap", 7.0, priority_alpha=0.3, priority_floor=2.0)
    fade_lap = make_replay_buffer(10, "fade_lap", 5.0)
    assert isinstance(lap.sampler, PrioritizedFadeSampler) and lap.sampler.fade is None
    assert (lap.sampler.alpha, lap.sampler.floor) == (0.3, 2.0)
    assert fade_lap.sampler.fade == 5.0 and fade_lap.sampler.priority.numel() == 10
    assert is_prioritized(lap) and is_prioritized(fade_lap)
    assert not is_prioritized(make_replay_buffer(10, "fade")) and not is_prioritized(
        make_replay_buffer(10, "uniform")
    )


@pytest.mark.parametrize("group", ["lap", "fade_lap"])
def test_replay_groups_set_the_huber_loss(group):
    cfg = compose_train_config([f"replay={group}"])
    assert cfg.replay.sampler == group and cfg.agent.critic_loss == "huber"
    assert (cfg.replay.priority_alpha, cfg.replay.priority_floor) == (0.4, 1.0)


# ---- in training ---------------------------------------------------------------------------

RUN = [
    *TINY,
    "frames_per_batch=1",  # episodes end on batch boundaries, so a resume can be exact
    "total_frames=5000",
    "agent.batch_size=32",  # updates start at frame 50, before the split run stops
    "replay.capacity=120",  # the three episodes write more: the storage wraps
    "learner=td3",  # plain critics: the runs these assertions were written on
    "schedule=none",  # the paper's batch sizes (up to 512) would not fit in 120
    "checkpoint.save_buffer=true",
    "checkpoint.best_eval_episodes=0",
]


def sampler_dump(run_dir):
    path = run_dir / "checkpoints" / "buffer" / "sampler"
    state = json.loads((path / "prioritized_fade_sampler.json").read_text())
    return state, torch.load(path / "priority.pt", weights_only=True)


@pytest.fixture(scope="module", params=["lap", "fade_lap"])
def prioritized_runs(request, tmp_path_factory):
    """An uninterrupted run of 3 episodes, and one stopped after 2 and resumed to 3."""
    root = tmp_path_factory.mktemp(request.param)
    whole, split = root / "whole", root / "split"
    config = [*RUN, f"replay={request.param}"]
    train(compose_train_config([*config, "total_episodes=3"]), whole)
    train(compose_train_config([*config, "total_episodes=2"]), split)
    updates_at_split = load_checkpoint(split / "checkpoints" / "last.pt")["agent"]["num_updates"]
    resumed, state = resume_run(split, ["total_episodes=3"])
    train(resumed, split, resume=state)
    return request.param, whole, split, updates_at_split


def test_training_updates_the_priorities(prioritized_runs):
    sampler, whole, _, _ = prioritized_runs
    state = load_checkpoint(whole / "checkpoints" / "last.pt")
    assert state["summary"]["status"] == "finished" and state["summary"]["episodes"] == 3
    assert state["config"]["replay"]["sampler"] == sampler
    assert state["config"]["agent"]["critic_loss"] == "huber"
    frames, updates = state["progress"]["frames"], state["agent"]["num_updates"]
    assert frames > 120 and updates > 0  # wrapped, and learned
    saved, priority = sampler_dump(whole)
    assert saved["fade"] == (None if sampler == "lap" else 7.0)
    assert saved["updates"] == updates  # one update_priority per gradient step
    assert saved["newest"] == (frames - 1) % 120
    # without update_priority every item would hold the first bound, floor ** alpha = 1;
    # TD errors below 1 count as 1, and a fall's (about 100) raises the bound new items get
    assert priority.min() == 1.0 and priority.max() > 1.0
    assert saved["bound"] >= float(priority.max())


def test_resume_reaches_the_state_of_an_uninterrupted_run(prioritized_runs):
    _, whole, split, updates_at_split = prioritized_runs
    assert updates_at_split > 0  # the saved sampler state had moved from its start
    a = load_checkpoint(whole / "checkpoints" / "last.pt")
    b = load_checkpoint(split / "checkpoints" / "last.pt")
    assert a["summary"]["episodes"] == b["summary"]["episodes"] == 3
    assert a["progress"] == b["progress"]
    assert a["agent"]["num_updates"] == b["agent"]["num_updates"]
    for key, value in a["agent"]["loss"].items():
        assert torch.equal(value, b["agent"]["loss"][key]), key
    for name in ("actor_optimizer", "critic_optimizer"):
        for i, moments in a["agent"][name]["state"].items():
            for key, value in moments.items():
                assert torch.equal(value, b["agent"][name]["state"][i][key]), (name, key)
    (state_a, priority_a), (state_b, priority_b) = sampler_dump(whole), sampler_dump(split)
    assert state_a == state_b
    assert torch.equal(priority_a, priority_b)
    returns = [
        [line.split(",")[2] for line in (run / "episodes.csv").read_text().splitlines()]
        for run in (whole, split)
    ]
    assert returns[0] == returns[1] and len(returns[0]) == 4
