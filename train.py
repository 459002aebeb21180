"""Train TD3 on BipedalWalker-v3: ``python train.py [env=hardcore] [schedule=cosine] ...``."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from walker_rl.cli import exit_on_bad_command_line
from walker_rl.config import ConfigError, load_train_config, register_defaults

register_defaults()

EXIT_CODES = {"interrupted": 130, "failed": 1}


class JobFailed(Exception):
    """In a multirun, a failed job raises this (Hydra records it) so the other jobs still run."""


def fail(message: str, code: int) -> None:
    """One line on stderr, then exit ``code``; in a multirun, fail this job only."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    print(f"error: {message}", file=sys.stderr)
    if HydraConfig.get().mode == RunMode.MULTIRUN:
        raise JobFailed(message)
    # everything is saved; a late Ctrl-C must not print a traceback while Python exits
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.exit(code)


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> float | None:
    """Trains one run; returns its objective (mean return of the last episodes) to sweepers."""
    from hydra.core.hydra_config import HydraConfig

    from walker_rl.checkpoint import CheckpointError
    from walker_rl.resume import refuse_existing_run, resume_run

    hydra_config = HydraConfig.get()
    run_dir = hydra_config.runtime.output_dir
    try:
        config = load_train_config(OmegaConf.to_container(cfg, resolve=True))
        if config.resume:
            config, checkpoint = resume_run(config.resume, hydra_config.overrides.task)
        else:
            checkpoint = None
            refuse_existing_run(run_dir)
    except (ConfigError, CheckpointError) as error:
        fail(str(error), 2)
    from walker_rl.training import NonFiniteError, train

    if checkpoint is None:
        with open(f"{run_dir}/config.yaml", "w") as file:
            file.write(OmegaConf.to_yaml(cfg, resolve=True))
    try:
        summary = train(config, run_dir, resume=checkpoint)
    except NonFiniteError as error:
        fail(str(error), 3)
    if summary.status != "finished":
        fail(
            f"run {summary.status} after {summary.episodes} episodes, {summary.frames} frames; "
            f"continue it with: python train.py resume={run_dir}",
            EXIT_CODES.get(summary.status, 1),
        )
    return summary.objective


if __name__ == "__main__":
    exit_on_bad_command_line(Path(__file__).resolve().parent.joinpath("conf"))
    main()
