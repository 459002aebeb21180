"""Module lookups in ``tensordict.base`` made once per process instead of at every call.

tensordict 0.14's ``TensorDict.from_any``, which every ``TensorDictModule`` call runs on each
output tensor, asks ``importlib.util.find_spec("pandas")`` each time, and for a module that
is not installed that walks ``sys.path`` with a ``stat`` per entry: 8% of an eager TD3
update here (docs/benchmarks.md). ``cache_module_lookups`` gives ``tensordict.base`` a
memoised ``find_spec``, so each module name is looked up once. Whether pandas (or h5py,
tqdm) is installed does not change while a run lasts, so nothing else changes.
``import walker_rl`` applies it, so that the training code, the entry points and
the benchmarks (``walker_rl.bench``, ``scripts/``) all run with it.

It is applied only to the tensordict it was measured on (``MEASURED_ON``, 0.14.x) and only
while ``tensordict.base`` still imports ``importlib`` as a module global, which is what it
replaces; on anything else it leaves tensordict alone. ``tests/test_tensordict_lookups.py``
fails when upstream changes what it patches.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import types

import tensordict
import tensordict.base

MEASURED_ON = (0, 14)  # tensordict major.minor the patch was measured and tested on


@functools.cache
def _find_spec(name: str, package: str | None = None):
    return importlib.util.find_spec(name, package)


def cache_module_lookups() -> bool:
    """Memoises ``find_spec`` for ``tensordict.base``; any other module keeps the real one.

    Returns whether the cache is in place: False on a tensordict other than ``MEASURED_ON``
    or one whose ``tensordict.base`` no longer holds ``importlib``, which it leaves as it is.

    Examples:
        >>> import tensordict.base
        >>> cache_module_lookups()
        True
        >>> tensordict.base.importlib.util.find_spec("json") is not None
        True
    """
    current = getattr(tensordict.base, "importlib", None)
    if isinstance(current, _CachedImportlib):
        return True
    if current is not importlib or not _is_measured_version(tensordict.__version__):
        return False
    tensordict.base.importlib = _CachedImportlib()
    return True


def _is_measured_version(version: str) -> bool:
    parts = version.split(".")[:2]
    return all(p.isdigit() for p in parts) and tuple(int(p) for p in parts) == MEASURED_ON


class _CachedImportlib(types.SimpleNamespace):
    """``importlib`` as ``tensordict.base`` sees it: the module, with a cached ``find_spec``."""

    def __init__(self) -> None:
        util = types.SimpleNamespace(**vars(importlib.util))
        util.find_spec = _find_spec
        super().__init__(**vars(importlib))
        self.util = util
