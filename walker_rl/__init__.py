"""walker-rl: TD3 with the enhancements of "Learning to walk with enhanced TD3" on TorchRL."""

from walker_rl.tensordict_lookups import cache_module_lookups

# here rather than in train.py/eval.py: the benchmarks (walker_rl.bench, scripts/) build the
# pipeline's agent themselves and their figures include the cache; a no-op on another tensordict
cache_module_lookups()

__version__ = "0.1.0"
