"""walker-rl: TD3 with the enhancements of "Learning to walk with enhanced TD3" on TorchRL."""

from walker_rl.tensordict_lookups import cache_module_lookups

cache_module_lookups()

__version__ = "0.1.0"
