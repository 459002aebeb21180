seed: 3
device: auto
threads: 1
total_frames: 2000000
total_episodes: 400
frames_per_batch: 10
compile: false
compile_backend: inductor
compile_batch_step: 32
progress: false
env:
  terrain: normal
  min_reward: ${env.recipe.min_reward}
  recipe:
    lr: 0.000526
    lr_end: 1.0e-05
    tau: 0.25
    tau_end: 0.05
    sigma_a: 0.18
    sigma_a_end: 0.05
    sigma_t: 0.2
    sigma_t_end: 0.2
    batch_size: 100
    batch_size_end: 512
    batch_size_kind: cosine
    min_reward: -8.0
    min_reward_end: -100.0
    horizon: 60
    stall_reward: 60.0
    buffer_size: 1500000
agent:
  hidden_sizes:
  - 400
  - 300
  lr: ${env.recipe.lr}
  tau: ${env.recipe.tau}
  gamma: 0.99
  sigma_a: ${env.recipe.sigma_a}
  sigma_t: ${env.recipe.sigma_t}
  noise_clip: 0.5
  policy_delay: 2
  batch_size: ${env.recipe.batch_size}
  updates_per_frame: 1.0
  learning_starts: 100
  random_init_episodes: 5
replay:
  sampler: uniform
  capacity: ${env.recipe.buffer_size}
  fade: 7.0
schedule:
  name: paper
  stall_reward: ${env.recipe.stall_reward}
  horizon: ${env.recipe.horizon}
  lr:
    kind: cosine
    end: ${env.recipe.lr_end}
    horizon_scale: 2.0
  tau:
    kind: linear
    end: ${env.recipe.tau_end}
    horizon_scale: 1.0
  sigma_a:
    kind: linear
    end: ${env.recipe.sigma_a_end}
    horizon_scale: 1.0
  sigma_t:
    kind: linear
    end: ${env.recipe.sigma_t_end}
    horizon_scale: 1.0
  min_reward:
    kind: linear
    end: ${env.recipe.min_reward_end}
    horizon_scale: 1.0
  batch_size:
    kind: ${env.recipe.batch_size_kind}
    end: ${env.recipe.batch_size_end}
    horizon_scale: 2.0
logger:
  backend: csv
  update_every: 1000
wandb:
  mode: null
  project: walker-rl
  entity: null
  group: null
  tags: []
checkpoint:
  every_episodes: 10
  save_buffer: false
  best_eval_episodes: 0
target_avg10: 300
resume: null
objective_episodes: 200
experiment: paper_normal
