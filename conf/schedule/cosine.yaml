# The paper's final set-up (paper_values) with every parameter on a cosine schedule over t'.
defaults:
  - paper_values
  - _self_

name: cosine
lr: {kind: cosine}
tau: {kind: cosine}
sigma_a: {kind: cosine}
sigma_t: {kind: cosine}
min_reward: {kind: cosine}
batch_size: {kind: cosine}
