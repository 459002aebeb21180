# @package _global_
# Paper section 1.5: min_reward, plus fade-weighted replay and 5 Xavier re-initialised episodes.
defaults:
  - min_reward
  - override /replay: fade

experiment: fade_random_init
agent:
  random_init_episodes: 5
