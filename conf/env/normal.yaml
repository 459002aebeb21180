# @package _global_
# BipedalWalker-v3, mostly even terrain; recipe = the paper's section 2 "Normal" row.
env:
  terrain: normal
  recipe:
    lr: 0.000526
    lr_end: 0.00001
    tau: 0.25
    tau_end: 0.05
    sigma_a: 0.18
    sigma_a_end: 0.05
    sigma_t: 0.2
    sigma_t_end: 0.2
    batch_size: 100
    batch_size_end: 512
    batch_size_kind: cosine
    min_reward: -8.0
    min_reward_end: -100.0
    horizon: 60
    stall_reward: 60.0
    buffer_size: 1500000
