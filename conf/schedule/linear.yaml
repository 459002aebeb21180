# The paper's final set-up (paper_values) with every parameter on a linear schedule over t'.
defaults:
  - paper_values
  - _self_

name: linear
lr: {kind: linear}
tau: {kind: linear}
sigma_a: {kind: linear}
sigma_t: {kind: linear}
min_reward: {kind: linear}
batch_size: {kind: linear}
