# @package _global_
# walker-rl's changes to the paper's TD3 learner, the default (docs/results.md has the
# measurements behind them). The paper's schedules (schedule=paper_values|linear|cosine|paper,
# and so experiment=paper_normal|paper_hardcore) pick learner=td3 instead.
defaults:
  - override /replay: lap   # replay prioritised by TD error, with LAP's Huber critic loss

agent:
  critic_layer_norm: true   # LayerNorm in the critics' hidden layers
  # four TD3 updates per env step on batches of 100 (conf/schedule/walker.yaml keeps the batch
  # at 100): fewer frames to 300 than two updates on the paper's growing batch
  updates_per_frame: 4
  # the 400 -> 300 products in bfloat16 on a CPU with bfloat16 instructions (float32 elsewhere):
  # about 1.9x faster compiled updates and 1.7x the frames per second there, and as few
  # episodes to 300 on five seeds (docs/results.md)
  hidden_matmul_dtype: auto
  # best.pt's candidates are a moving average of the actor's weights over about 1,000 env
  # steps: on seeds 0-4 its best.pt fell 7 times in 100 evaluation episodes against 14 when
  # the online actor was scored; 300 at a median of 89 episodes against 85 and 56,152 frames
  # against 34,677: the average walks a round at another episode than the actor, which moves
  # the walking_lr cap, and the runs part there (docs/results.md)
  candidate_average_frames: 1000
env:
  recipe:
    # soft-update rate per target update, start -> end. The paper tuned 0.25 -> 0.05 at one
    # update per frame, where policy_delay 2 moves the targets once every two frames; four
    # updates per frame move them twice per frame, so 0.07 -> 0.0125 gives the paper's pace
    # per frame (1 - 0.93^4 = 25% per two frames, 1 - 0.9875^4 = 5%) on either terrain
    tau: 0.07
    tau_end: 0.0125
# torch.compile the losses: the fixed batch size compiles one graph, and compiled updates run
# faster than eager ones (docs/benchmarks.md); without a working C++ compiler it runs eager
compile: true
