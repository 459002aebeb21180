# TorchRL's RandomSampler: every stored transition equally likely.
sampler: uniform
