# @package _global_
# Paper fig. 3: the initial TD3 set-up (section 1.3), uniform replay, no clipping, no schedule.
defaults:
  - override /learner: td3   # the paper's learner, unscheduled
  - override /schedule: none
experiment: baseline
