"""FadeSampler draws age ranks with the paper's weights, after wrap-around and reloads too."""

import pickle

import pytest
import torch
from tensordict import TensorDict

from walker_rl.replay import DirectGatherStorage, FadeSampler, make_replay_buffer

CAPACITY = 200
DRAWS = 60_000


def fill(buffer, start: int, count: int) -> None:
    buffer.extend(TensorDict({"i": torch.arange(start, start + count)}, batch_size=[count]))


def age_rank_frequencies(buffer, newest_item: int, n: int) -> torch.Tensor:
    torch.manual_seed(0)  # the 4-standard-error checks then pass or fail whatever ran before
    items = buffer.sample(DRAWS)["i"]
    ranks = n - (newest_item - items)  # newest item has rank n, the oldest stored rank 1
    assert ranks.min() >= 1 and ranks.max() <= n
    return torch.bincount(ranks, minlength=n + 1)[1:].double() / DRAWS


def assert_matches_fade_weights(freq: torch.Tensor, sampler: FadeSampler) -> None:
    """Compares in 10 age-rank bins; 4 standard errors of a binomial at 60k draws."""
    expected = sampler.age_rank_probabilities(freq.numel())
    observed_bins = freq.reshape(10, -1).sum(1)
    expected_bins = expected.reshape(10, -1).sum(1)
    tolerance = 4 * torch.sqrt(expected_bins * (1 - expected_bins) / DRAWS) + 1e-4
    assert torch.all((observed_bins - expected_bins).abs() <= tolerance), (
        observed_bins,
        expected_bins,
    )


@pytest.mark.parametrize("fade", [0.5, 7.0, 30.0])
def test_distribution_before_wrap(fade):
    buffer = make_replay_buffer(CAPACITY, "fade", fade)
    fill(buffer, 0, 150)
    assert_matches_fade_weights(age_rank_frequencies(buffer, 149, 150), buffer.sampler)


def test_distribution_after_wrap_around():
    buffer = make_replay_buffer(CAPACITY, "fade", 7.0)
    fill(buffer, 0, 130)
    for start in range(130, 470, 17):  # many writes, wrapping the circular storage twice
        fill(buffer, start, 17)
    newest = 470 - 1
    freq = age_rank_frequencies(buffer, newest, CAPACITY)
    assert_matches_fade_weights(freq, buffer.sampler)
    assert buffer.sample(5000)["i"].min() >= newest - CAPACITY + 1  # overwritten items gone


def test_oldest_items_rarer_than_newest():
    buffer = make_replay_buffer(CAPACITY, "fade", 7.0)
    fill(buffer, 0, CAPACITY)
    freq = age_rank_frequencies(buffer, CAPACITY - 1, CAPACITY)
    assert freq[:20].sum() < 0.01 and freq[-20:].sum() > 0.1


def test_state_survives_state_dict_and_dumps(tmp_path):
    buffer = make_replay_buffer(CAPACITY, "fade", 7.0)
    fill(buffer, 0, 130)
    fill(buffer, 130, 150)  # wrapped: newest item 279 sits at storage index 79
    state = buffer.state_dict()
    buffer.dumps(tmp_path / "rb")

    for restore in ("state_dict", "loads"):
        fresh = make_replay_buffer(CAPACITY, "fade", 1.0)
        if restore == "state_dict":
            fresh.load_state_dict(state)
        else:
            fresh.loads(tmp_path / "rb")
        assert fresh.sampler.fade == 7.0
        assert_matches_fade_weights(age_rank_frequencies(fresh, 279, CAPACITY), fresh.sampler)


def test_sampler_pickles():
    sampler = pickle.loads(pickle.dumps(FadeSampler(3.0)))
    assert sampler.fade == 3.0


@pytest.mark.parametrize("fade", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_fade_is_refused(fade):
    with pytest.raises(ValueError, match="fade="):
        FadeSampler(fade)


def test_uniform_buffer_is_torchrl_random_sampler():
    from torchrl.data import RandomSampler

    assert isinstance(make_replay_buffer(10, "uniform").sampler, RandomSampler)
    with pytest.raises(ValueError, match="replay.sampler='prioritized'"):
        make_replay_buffer(10, "prioritized")


@pytest.mark.parametrize(
    ("index", "gathered_directly"),
    [
        (torch.tensor([0, 5, 29, 5]), True),  # a sampler's
        (torch.tensor([[1, 2], [3, 29]], dtype=torch.int32), True),
        (torch.tensor([-1, 3]), False),  # negative: relative to the filled length
        (torch.arange(30) % 2 == 0, False),  # a mask over the filled rows
        (slice(2, 7), False),
        (7, False),
        (torch.tensor([], dtype=torch.long), False),
    ],
    ids=["sampled", "int32-2d", "negative", "mask", "slice", "int", "empty"],
)
@pytest.mark.parametrize("written", [30, 130], ids=["partly-filled", "full-and-wrapped"])
def test_direct_gather_storage_gets_what_lazy_tensor_storage_gets(
    monkeypatch, index, gathered_directly, written
):
    from torchrl.data import LazyTensorStorage

    capacity = 100 if written < 100 else 30
    fields = {"i": torch.arange(written), "next": {"x": torch.randn(written, 3)}}
    data = TensorDict(fields, [written])
    ours, theirs = DirectGatherStorage(capacity), LazyTensorStorage(capacity)
    for storage in (ours, theirs):
        storage.set(torch.arange(written) % capacity, data)
    expected = theirs.get(index)
    if gathered_directly and written < capacity:  # a full storage is indexed by TorchRL's get

        def refuse(*_args):
            raise AssertionError("went through LazyTensorStorage.get")

        monkeypatch.setattr(LazyTensorStorage, "get", refuse)
    assert (ours.get(index) == expected).all()


def test_direct_gather_storage_refuses_rows_beyond_the_filled_length():
    storage = DirectGatherStorage(100)
    storage.set(torch.arange(30), TensorDict({"i": torch.arange(30)}, [30]))
    with pytest.raises(IndexError):
        storage.get(torch.tensor([3, 30]))  # row 30 is allocated but was never written
