# @package _global_
# Paper fig. 7: the final hardcore set-up (fade replay, t' = 800, stall reward 280).
defaults:
  - override /env: hardcore
  - override /schedule: paper

experiment: paper_hardcore
