"""Train TD3 on BipedalWalker-v3: ``python train.py [env=hardcore] [schedule=cosine] ...``.

``seed`` takes 0..2**31 - 1 (``walker_rl.config.MAX_SEED``). TorchRL's INFO lines are kept out
of the output; ``RL_LOGGING_LEVEL=INFO python train.py ...`` shows them.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from walker_rl.cli import EXIT_CODES, SweepInterrupted, fail, output_dir_error, run_entry_point
from walker_rl.config import ConfigError, TrainConfig
from walker_rl.config_loading import RESUME_RECORD_PREFIX, load_train_config, register_defaults

register_defaults()


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> float | None:
    """Trains one run; returns its objective (mean return of the last episodes) to sweepers."""
    from hydra.core.hydra_config import HydraConfig

    from walker_rl.checkpoint import CheckpointError
    from walker_rl.resume import refuse_existing_run, resume_run

    hydra_config = HydraConfig.get()
    run_dir = hydra_config.runtime.output_dir
    try:
        if cfg.resume:  # the run's own config, not this composition's defaults, is checked
            config, checkpoint = resume_run(str(cfg.resume), hydra_config.overrides.task)
        else:
            config = load_train_config(OmegaConf.to_container(cfg, resolve=True))
            checkpoint = None
            refuse_existing_run(run_dir)
    except (ConfigError, CheckpointError) as error:
        record = Path(run_dir, hydra_config.output_subdir or ".")
        if cfg.resume and record.name.startswith(RESUME_RECORD_PREFIX):
            # the refused resume's own Hydra record, written a moment ago
            shutil.rmtree(record, ignore_errors=True)
        fail(str(error), EXIT_CODES["bad_input"])
    from walker_rl.training import NonFiniteError, train

    if checkpoint is None:
        with open(f"{run_dir}/config.yaml", "w") as file:
            file.write(OmegaConf.to_yaml(cfg, resolve=True))
    try:
        summary = train(config, run_dir, resume=checkpoint)
    except NonFiniteError as error:
        fail(str(error), EXIT_CODES["non_finite"])
    except KeyboardInterrupt:  # Ctrl-C while the run was being set up: nothing trained yet
        fail(f"interrupted before training started in {run_dir}", EXIT_CODES["interrupted"])
    if summary.status != "finished":
        fail(
            f"run {summary.status} after {summary.episodes} episodes, {summary.frames} frames; "
            f"continue it with: python train.py resume={run_dir}",
            EXIT_CODES.get(summary.status, 1),
        )
    return summary.objective


if __name__ == "__main__":
    run_entry_point(
        main,
        Path(__file__).resolve().parent.joinpath("conf"),
        TrainConfig,
        also=output_dir_error,
        stops=(SweepInterrupted,),
    )
