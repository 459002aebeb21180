seed: 6
device: auto
threads: 1
total_frames: 2000000
total_episodes: 200
frames_per_batch: 10
compile: true
compile_backend: inductor
compile_batch_step: 32
compile_min_frames: 5000
progress: false
env:
  terrain: normal
  min_reward: -8.0
  recipe:
    lr: 0.000526
    lr_end: 1.0e-05
    tau: 0.07
    tau_end: 0.0125
    sigma_a: 0.18
    sigma_a_end: 0.05
    sigma_t: 0.3
    sigma_t_end: 0.3
    batch_size: 100
    batch_size_end: 512
    batch_size_kind: cosine
    min_reward: -8.0
    min_reward_end: -100.0
    horizon: 60
    stall_reward: 60.0
    buffer_size: 1500000
agent:
  kind: td3
  hidden_sizes:
  - 400
  - 300
  lr: 0.000526
  tau: 0.07
  gamma: 0.99
  n_steps: 1
  sigma_a: 0.18
  exploration_noise: gaussian
  noise_exponent: 1.0
  sigma_t: 0.3
  noise_clip: 0.5
  policy_delay: 2
  batch_size: 100
  updates_per_frame: 4
  learning_starts: 100
  random_init_episodes: 5
  critic_layer_norm: true
  actor_layer_norm: false
  critic_loss: huber
  acting_average_frames: 0
  candidate_average_frames: 1000
  hidden_matmul_dtype: auto
  fork:
    system_hidden_sizes:
    - 400
    - 300
    reward_hidden_sizes:
    - 256
    - 256
    model_lr: 0.0003
    horizon: 2
    weight: 0.6
    adaptive_weight: true
    weight_return: 320.0
    model_error_threshold: 0.01
replay:
  sampler: lap
  capacity: 1500000
  fade: 7.0
  priority_alpha: 0.4
  priority_floor: 1.0
  reclip_rewards: false
schedule:
  name: walker
  stall_reward: 60.0
  horizon: 60
  lr:
    kind: cosine
    end: 1.0e-05
    horizon_scale: 2.0
    before_trigger: null
  tau:
    kind: linear
    end: 0.0125
    horizon_scale: 1.0
    before_trigger: null
  sigma_a:
    kind: linear
    end: 0.05
    horizon_scale: 1.0
    before_trigger: 0.3
  sigma_t:
    kind: linear
    end: 0.3
    horizon_scale: 1.0
    before_trigger: 0.2
  min_reward:
    kind: linear
    end: -100.0
    horizon_scale: 1.0
    before_trigger: null
  batch_size:
    kind: constant
    end: 512
    horizon_scale: 2.0
    before_trigger: null
  updates_per_frame:
    kind: constant
    end: null
    horizon_scale: 1.0
    before_trigger: null
  walking_sigma_a: null
  walking_lr: 0.0001
  walking_updates_per_frame: null
  walking_return: 300.0
  walking_training_return: null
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
  save_buffer: true
  best_eval_episodes: 10
  keep_candidates: true
target_avg10: 300
resume: null
objective_episodes: 200
experiment: null
