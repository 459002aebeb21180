# @package _global_
# The paper's final set-up for the chosen env (env.recipe): start values, buffer size, stall
# reward, horizon t' and end values, plus 5 episodes of random re-initialisation. On its own
# every parameter holds its start value; linear, cosine and paper choose how they move.
# The paper's schedules come with the paper's learner.
defaults:
  - override /learner: td3
agent:
  lr: ${env.recipe.lr}
  tau: ${env.recipe.tau}
  sigma_a: ${env.recipe.sigma_a}
  sigma_t: ${env.recipe.sigma_t}
  batch_size: ${env.recipe.batch_size}
  random_init_episodes: 5
env:
  min_reward: ${env.recipe.min_reward}
replay:
  capacity: ${env.recipe.buffer_size}
schedule:
  name: paper_values
  stall_reward: ${env.recipe.stall_reward}
  horizon: ${env.recipe.horizon}
  lr: {end: "${env.recipe.lr_end}"}
  tau: {end: "${env.recipe.tau_end}"}
  sigma_a: {end: "${env.recipe.sigma_a_end}"}
  sigma_t: {end: "${env.recipe.sigma_t_end}"}
  min_reward: {end: "${env.recipe.min_reward_end}"}
  batch_size: {end: "${env.recipe.batch_size_end}"}
