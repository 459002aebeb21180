# python eval.py checkpoint=PATH [episodes=100] [env=hardcore] [video=true] [video_format=gif]
# Every key is declared and documented in walker_rl/config.py (EvalConfig).
defaults:
  - eval_defaults
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  run:
    dir: outputs/eval/${now:%Y-%m-%d}/${now:%H-%M-%S}
  job:
    chdir: false
