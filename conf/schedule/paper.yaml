# The paper's mix (section 1.6): cosine learning rate, batch size cosine on normal and linear
# on hardcore (env.recipe.batch_size_kind), both over 2 t'; linear for everything else.
defaults:
  - paper_values
  - _self_

name: paper
lr: {kind: cosine, horizon_scale: 2.0}
tau: {kind: linear}
sigma_a: {kind: linear}
sigma_t: {kind: linear}
min_reward: {kind: linear}
batch_size: {kind: "${env.recipe.batch_size_kind}", horizon_scale: 2.0}
