# @package _global_
# The paper's search (section 1.4): Optuna's TPE over the learning rate in [0.0001, 0.005]
# and tau in [0.01, 1], 10 trials of 400 episodes, maximising the mean return of the last 200.
#   python train.py -m hparams_search=optuna
#   python train.py -m hparams_search=optuna hydra.sweeper.n_trials=4 total_episodes=100 objective_episodes=50
defaults:
  - override /learner: td3      # the paper searched its initial, unscheduled TD3
  - override /schedule: none
  - override /hydra/sweeper: optuna
  - override /hydra/sweeper/sampler: tpe

total_episodes: 400
objective_episodes: 200
progress: false

hydra:
  mode: MULTIRUN
  sweeper:
    direction: maximize
    study_name: walker_lr_tau
    storage: null
    n_trials: 10
    n_jobs: 1
    sampler:
      seed: 0
    params:
      agent.lr: interval(0.0001, 0.005)
      agent.tau: interval(0.01, 1.0)
