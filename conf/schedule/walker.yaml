# @package _global_
# walker-rl's recipe, the default: the paper's final set-up and schedule mix (schedule=paper)
# for the chosen env, with walker-rl's learner (conf/learner/walker.yaml) kept, and the batch
# size held at agent.batch_size (100): the learner takes more updates rather than larger ones.
# Once best.pt's actor has walked a whole scoring round, the learning rate stays at or below
# walking_lr: on five paired seeds that reached a 10-episode average of 300 at a median of 94
# episodes against at least 116 without it (docs/results.md). schedule.walking_lr=null turns it off.
defaults:
  - paper@schedule
  - override /learner: walker
  - _self_

schedule:
  name: walker
  batch_size: {kind: constant}
  walking_lr: 0.0001
