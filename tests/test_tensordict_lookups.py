"""walker_rl.tensordict_lookups: tensordict's module calls stop searching sys.path each time."""

import importlib
import importlib.util
import inspect

import tensordict
import tensordict.base
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule

import walker_rl  # noqa: F401  (importing the package applies cache_module_lookups)
from walker_rl.tensordict_lookups import MEASURED_ON, _CachedImportlib, cache_module_lookups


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


def test_upstream_still_has_what_the_patch_replaces():
    """Fails when tensordict changes what the patch relies on: then measure and adapt it."""
    major, minor = (int(p) for p in tensordict.__version__.split(".")[:2])
    assert (major, minor) == MEASURED_ON, f"tensordict {tensordict.__version__}: remeasure"
    # from_any looks pandas up through the module global ``importlib`` of tensordict.base ...
    source = inspect.getsource(TensorDictBase.from_any)
    assert 'importlib.util.find_spec("pandas")' in source
    assert "import importlib" not in source  # ... not a local import the patch cannot reach
    assert isinstance(tensordict.base.importlib, _CachedImportlib)  # which import walker_rl set
    assert cache_module_lookups() is True


def test_another_tensordict_is_left_alone(monkeypatch):
    monkeypatch.setattr(tensordict.base, "importlib", importlib)
    monkeypatch.setattr(tensordict, "__version__", "0.15.0")
    assert cache_module_lookups() is False
    assert tensordict.base.importlib is importlib
    monkeypatch.setattr(tensordict, "__version__", "0.14.9")
    assert cache_module_lookups() is True
    assert isinstance(tensordict.base.importlib, _CachedImportlib)


def test_a_tensordict_base_without_importlib_is_left_alone(monkeypatch):
    monkeypatch.delattr(tensordict.base, "importlib")
    assert cache_module_lookups() is False
    assert not hasattr(tensordict.base, "importlib")
