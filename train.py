"""Train TD3 on BipedalWalker-v3: ``python train.py [env=hardcore] [schedule=cosine] ...``.

``seed`` takes 0..2**31 - 1 (``walker_rl.config.MAX_SEED``). TorchRL's INFO lines are kept out
of the output; ``RL_LOGGING_LEVEL=INFO python train.py ...`` shows them.
"""

from __future__ import annotations

import shutil
import signal
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from walker_rl.cli import INTERRUPTED_EXIT_CODE, output_dir_error, run_entry_point
from walker_rl.config import ConfigError, TrainConfig
from walker_rl.config_loading import load_train_config, register_defaults

register_defaults()

EXIT_CODES = {"interrupted": INTERRUPTED_EXIT_CODE, "failed": 1}


class JobFailed(Exception):
    """In a multirun, a failed job raises this (Hydra records it) so the other jobs still run."""


class SweepInterrupted(BaseException):
    """Ends a multirun after Ctrl-C: Hydra's launchers record a job's ``Exception`` and start
    the next job, but let a ``BaseException`` through."""


def fail(message: str, code: int) -> None:
    """One line on stderr, then exit ``code``; in a multirun, fail this job only, or stop the
    whole sweep when the job was interrupted."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    hydra_config = HydraConfig.get()
    if hydra_config.mode == RunMode.MULTIRUN and code == EXIT_CODES["interrupted"]:
        from walker_rl.sweep import mark_interrupted, write_sweep_summary

        sweep_dir, job = hydra_config.sweep.dir, hydra_config.job.num
        mark_interrupted(sweep_dir, job)
        write_sweep_summary(sweep_dir)
        print(
            f"error: sweep interrupted in job {job}, later jobs not started "
            f"({sweep_dir}/summary.md): {message}",
            file=sys.stderr,
        )
        raise SweepInterrupted(message)
    print(f"error: {message}", file=sys.stderr)
    if hydra_config.mode == RunMode.MULTIRUN:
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
        if cfg.resume:  # the run's own config, not this composition's defaults, is checked
            config, checkpoint = resume_run(str(cfg.resume), hydra_config.overrides.task)
        else:
            config = load_train_config(OmegaConf.to_container(cfg, resolve=True))
            checkpoint = None
            refuse_existing_run(run_dir)
    except (ConfigError, CheckpointError) as error:
        record = Path(run_dir, hydra_config.output_subdir or ".")
        if cfg.resume and record.name.startswith(".hydra-resume-"):
            # the refused resume's own Hydra record, written a moment ago
            shutil.rmtree(record, ignore_errors=True)
        fail(str(error), 2)
    from walker_rl.training import NonFiniteError, train

    if checkpoint is None:
        with open(f"{run_dir}/config.yaml", "w") as file:
            file.write(OmegaConf.to_yaml(cfg, resolve=True))
    try:
        summary = train(config, run_dir, resume=checkpoint)
    except NonFiniteError as error:
        fail(str(error), 3)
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
