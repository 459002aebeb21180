# @package _global_
# walker-rl's recipe, the default: the paper's final set-up and schedule mix (schedule=paper)
# for the chosen env, with walker-rl's learner (conf/learner/walker.yaml) kept.
defaults:
  - paper@schedule
  - override /learner: walker
  - _self_

schedule:
  name: walker
