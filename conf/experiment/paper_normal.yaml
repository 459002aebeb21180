# @package _global_
# Paper fig. 6: the final normal set-up, section 2's table with the paper's schedule mix.
defaults:
  - override /env: normal
  - override /schedule: paper

experiment: paper_normal
