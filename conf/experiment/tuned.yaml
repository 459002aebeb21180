# @package _global_
# Paper fig. 4: the Optuna-tuned learning rate and tau (section 1.4). The lr is as the paper
# writes it (0.00526), ten times its final table's 0.000526 and outside its search range.
defaults:
  - override /learner: td3   # the paper's learner, unscheduled
  - override /schedule: none
experiment: tuned
agent:
  lr: 0.00526
  tau: 0.25
