"""walker-rl: TD3 with the enhancements of "Learning to walk with enhanced TD3" on TorchRL."""

__version__ = "0.1.0"
