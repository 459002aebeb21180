# @package _global_
# walker-rl's changes to the paper's TD3 learner, the default (docs/results.md has the
# measurements behind them). The paper's schedules (schedule=paper_values|linear|cosine|paper,
# and so experiment=paper_normal|paper_hardcore) pick learner=td3 instead.
defaults:
  - override /replay: lap   # replay prioritised by TD error, with LAP's Huber critic loss
agent:
  critic_layer_norm: true   # LayerNorm in the critics' hidden layers
  updates_per_frame: 2      # two TD3 updates per env step (median 80 episodes to 300 against 107 with one)
