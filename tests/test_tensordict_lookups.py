"""walker_rl.tensordict_lookups: tensordict's module calls stop searching sys.path each time."""

import importlib
import importlib.util

import tensordict.base
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

import walker_rl  # noqa: F401  (importing the package applies cache_module_lookups)


def count_find_spec_calls(monkeypatch) -> list[str]:
    calls: list[str] = []
    real = importlib.util.find_spec

    def counting(name, package=None):
        calls.append(name)
        return real(name, package)

    monkeypatch.setattr(importlib.util, "find_spec", counting)
    return calls


def module_calls(n: int) -> None:
    module = TensorDictModule(torch.nn.Linear(3, 2), in_keys=["x"], out_keys=["y"])
    for _ in range(n):
        out = module(TensorDict({"x": torch.ones(4, 3)}, [4]))
    assert out["y"].shape == (4, 2)


def test_module_calls_look_pandas_up_at_most_once(monkeypatch):
    calls = count_find_spec_calls(monkeypatch)
    module_calls(50)
    assert calls.count("pandas") <= 1  # once if nothing looked it up before this test


def test_without_the_cache_every_module_call_looks_pandas_up(monkeypatch):
    monkeypatch.setattr(tensordict.base, "importlib", importlib)
    calls = count_find_spec_calls(monkeypatch)
    module_calls(50)
    assert calls.count("pandas") >= 50
