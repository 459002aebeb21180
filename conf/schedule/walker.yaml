# @package _global_
# walker-rl's recipe, the default: the paper's final set-up and schedule mix (schedule=paper)
# for the chosen env, with walker-rl's learner (conf/learner/walker.yaml) kept, and the batch
# size held at agent.batch_size (100): the learner takes more updates rather than larger ones.
defaults:
  - paper@schedule
  - override /learner: walker
  - _self_

schedule:
  name: walker
  batch_size: {kind: constant}
