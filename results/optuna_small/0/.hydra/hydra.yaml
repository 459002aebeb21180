hydra:
  run:
    dir: ${first_of:${resume},outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${env.terrain}_s${seed}}
  sweep:
    dir: results/optuna_small
    subdir: ${hydra.job.num}
  launcher:
    _target_: hydra._internal.core_plugins.basic_launcher.BasicLauncher
  sweeper:
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 0
      consider_prior: true
      prior_weight: 1.0
      consider_magic_clip: true
      consider_endpoints: false
      n_startup_trials: 10
      n_ei_candidates: 24
      multivariate: false
      warn_independent_sampling: true
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    direction: maximize
    storage: null
    study_name: walker_lr_tau
    n_trials: 4
    n_jobs: 1
    max_failure_rate: 0.0
    search_space: null
    params:
      agent.lr: interval(0.0001, 0.005)
      agent.tau: interval(0.01, 1.0)
    custom_search_space: null
  help:
    app_name: ${hydra.job.name}
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    root: null
    disable_existing_loggers: false
  job_logging:
    version: 1
    root: null
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks:
    sweep_summary:
      _target_: walker_rl.sweep.SweepSummary
  output_subdir: ${output_subdir:${resume},${now:%Y-%m-%d_%H-%M-%S}}
  overrides:
    hydra:
    - hydra.sweeper.n_trials=4
    - hydra.sweep.dir=results/optuna_small
    task:
    - agent.lr=0.002789186169243891
    - agent.tau=0.7180374727086953
    - hparams_search=optuna
    - total_episodes=30
    - objective_episodes=10
    - env.min_reward=-10
  job:
    name: train
    chdir: false
    override_dirname: agent.lr=0.002789186169243891,agent.tau=0.7180374727086953,env.min_reward=-10,hparams_search=optuna,objective_episodes=10,total_episodes=30
    id: '0'
    num: 0
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/main
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/main/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: /work/main/results/optuna_small/0
    choices:
      hparams_search: optuna
      experiment: null
      logger: csv
      schedule: none
      env: normal
      replay: uniform
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: none
      hydra/hydra_logging: none
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: optuna
      hydra/sweeper/sampler: tpe
      hydra/launcher: basic
      hydra/output: default
  verbose: false
