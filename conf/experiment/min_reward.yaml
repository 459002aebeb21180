# @package _global_
# Paper fig. 5: tuned, plus a capped minimum reward of -10 (a fall costs -10, not -100).
defaults:
  - tuned

experiment: min_reward
env:
  min_reward: -10.0
