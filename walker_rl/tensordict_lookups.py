"""Module lookups in ``tensordict.base`` made once per process instead of at every call.

tensordict 0.14's ``TensorDict.from_any``, which every ``TensorDictModule`` call runs on each
output tensor, asks ``importlib.util.find_spec("pandas")`` each time, and for a module that
is not installed that walks ``sys.path`` with a ``stat`` per entry: 8% of an eager TD3
update here (``scripts/update_variants.py``, docs/benchmarks.md). ``cache_module_lookups`` gives
``tensordict.base`` a memoised ``find_spec``, so each module name is looked up once. Whether
pandas (or h5py, tqdm) is installed does not change while a run lasts, so nothing else
changes. ``import walker_rl`` applies it.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import types

import tensordict.base


@functools.cache
def _find_spec(name: str, package: str | None = None):
    return importlib.util.find_spec(name, package)


def cache_module_lookups() -> None:
    """Memoises ``find_spec`` for ``tensordict.base``; any other module keeps the real one.

    Examples:
        >>> import tensordict.base
        >>> cache_module_lookups()
        >>> tensordict.base.importlib.util.find_spec("json") is not None
        True
    """
    if not isinstance(tensordict.base.importlib, _CachedImportlib):
        tensordict.base.importlib = _CachedImportlib()


class _CachedImportlib(types.SimpleNamespace):
    """``importlib`` as ``tensordict.base`` sees it: the module, with a cached ``find_spec``."""

    def __init__(self) -> None:
        util = types.SimpleNamespace(**vars(importlib.util))
        util.find_spec = _find_spec
        super().__init__(**vars(importlib))
        self.util = util
