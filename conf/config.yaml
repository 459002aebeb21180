# python train.py [group=option ...] [key=value ...]
# Every key, its default (the paper's initial TD3 set-up, section 1.3) and its meaning are
# declared in walker_rl/config.py; `python train.py --cfg job` prints the composed config.
defaults:
  - train_defaults
  - _self_
  - replay: uniform
  - env: normal          # normal | hardcore (hardcore picks replay=fade, as the paper; learner=walker, lap)
  - learner: walker      # walker | td3 (the paper's schedules pick td3)
  - agent: td3           # td3 | fork (TD3-FORK's forward-looking actor, agent.fork.*)
  - schedule: walker     # walker | none | paper_values | linear | cosine | paper
  - logger: csv          # csv | none | wandb | tensorboard
  - experiment: null     # a file of conf/experiment/, e.g. experiment=paper_normal
  - hparams_search: null # optuna: the paper's lr/tau search (python train.py -m hparams_search=optuna)
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  run:  # resume=RUN_DIR continues in RUN_DIR itself
    dir: ${first_of:${resume},outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${env.terrain}_s${seed}}
  output_subdir: ${output_subdir:${resume},${now:%Y-%m-%d_%H-%M-%S}}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  callbacks:
    sweep_summary:  # a multirun ends with summary.md / summary.csv in its sweep dir
      _target_: walker_rl.sweep.SweepSummary
