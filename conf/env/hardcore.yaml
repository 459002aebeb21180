# @package _global_
# BipedalWalker-v3 with hardcore=True (stumps, stairs, pits); recipe = the paper's
# section 2 "Hardcore" row. The paper sampled hardcore replays with the fade weights.
defaults:
  - override /replay: fade

env:
  terrain: hardcore
  recipe:
    lr: 0.000526
    lr_end: 0.00005
    tau: 0.25
    tau_end: 0.05
    sigma_a: 0.18
    sigma_a_end: 0.1
    sigma_t: 0.2
    sigma_t_end: 0.125
    batch_size: 100
    batch_size_end: 512
    batch_size_kind: linear
    min_reward: -8.0
    min_reward_end: -30.0
    horizon: 800
    stall_reward: 280.0
    buffer_size: 2000000
