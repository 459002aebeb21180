# @package _global_
# Paper fig. 4: the Optuna-tuned learning rate and tau (section 1.4).
experiment: tuned
agent:
  lr: 0.00526
  tau: 0.25
