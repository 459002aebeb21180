# @package _global_
# walker-rl's recipe, the default: the paper's final set-up and schedule mix (schedule=paper)
# for the chosen env, with walker-rl's learner (conf/learner/walker.yaml) kept, and the batch
# size held at agent.batch_size (100): the learner takes more updates rather than larger ones.
# Once best.pt's actor has walked a whole scoring round, the learning rate stays at or below
# walking_lr: on five paired seeds that reached a 10-episode average of 300 at a median of 94
# episodes against at least 116 without it (docs/results.md); capped at 0.00003 instead, seeds 0-4
# of this default reached 300 sooner on two and later on three. schedule.walking_lr=null: no cap.
# Two updates per frame from that round on (schedule.walking_updates_per_frame=2, off) took
# fewer updates but reached 300 later on four of six seeds (docs/results.md).
# Until the trigger the exploration noise is 0.3, then the schedule runs from the recipe's 0.18:
# on seeds 0-9 the trigger came at a median episode of 29 against 39 (docs/results.md).
# schedule.sigma_a.before_trigger=null keeps 0.18 before the trigger too.
# The target-smoothing noise (sigma_t) is the recipe's 0.2 until the trigger and 0.3 from it
# on: on seeds 0-4 of a CPU without bfloat16 instructions, each run the same as with 0.2 up
# to its trigger, 300 came sooner on every seed, at a median of 86 episodes against 103
# (docs/results.md). schedule.sigma_t.before_trigger=null agent.sigma_t=0.2
# schedule.sigma_t.end=0.2 keeps 0.2 throughout (on hardcore, not measured with the change:
# the recipe's 0.2 -> 0.125 is agent.sigma_t=0.2 schedule.sigma_t.end=0.125).
defaults:
  - paper@schedule
  - override /learner: walker
  - _self_

agent:
  sigma_t: 0.3

schedule:
  name: walker
  batch_size: {kind: constant}
  sigma_a: {before_trigger: 0.3}
  sigma_t: {before_trigger: 0.2, end: 0.3}
  walking_lr: 0.0001
