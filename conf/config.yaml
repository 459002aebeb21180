# python train.py [group=option ...] [key=value ...]
# Every key is documented where it is declared, in walker_rl/config.py.
# Values here are the paper's initial TD3 set-up (section 1.3); groups below override them.
defaults:
  - _self_
  - replay: uniform
  - env: normal          # normal | hardcore (hardcore also picks replay=fade, as the paper)
  - schedule: none       # none | paper_values | linear | cosine | paper
  - logger: csv          # csv | none
  - experiment: null     # a file of conf/experiment/, e.g. experiment=paper_normal
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

seed: 0
device: auto             # auto | cpu | cuda | cuda:N
threads: 1
total_frames: 2000000
total_episodes: null
target_avg10: null       # stop early once the 10-episode average return reaches this
frames_per_batch: 1
progress: true
experiment: null

agent:
  hidden_sizes: [400, 300]
  lr: 0.0003
  tau: 0.05
  gamma: 0.99
  sigma_a: 0.1
  sigma_t: 0.2
  noise_clip: 0.5
  policy_delay: 2
  batch_size: 100
  updates_per_frame: 1.0
  learning_starts: 100
  random_init_episodes: 0

replay:
  capacity: 1000000
  fade: 7.0

checkpoint:
  every_episodes: 10

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${env.terrain}_s${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
