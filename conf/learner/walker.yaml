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
# torch.compile the losses: the fixed batch size compiles one graph, and compiled updates run
# faster than eager ones (docs/benchmarks.md); without a working C++ compiler it runs eager
compile: true
