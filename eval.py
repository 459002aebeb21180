"""Score a trained walker: ``python eval.py checkpoint=RUN_DIR_OR_PT [episodes=100] ...``.

Episode i runs with env seed ``seed + i``; ``seed`` takes 0..2**31 - 1. TorchRL's INFO lines
are kept out of the output; ``RL_LOGGING_LEVEL=INFO python eval.py ...`` shows them.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from walker_rl.cli import EXIT_CODES, eval_output_dir_error, fail, run_entry_point
from walker_rl.config import ConfigError, EvalConfig
from walker_rl.config_loading import load_config, register_defaults

register_defaults()


@hydra.main(version_base="1.3", config_path="conf/eval", config_name="eval")
def main(cfg: DictConfig) -> float:
    """Scores one checkpoint; returns its mean return (what a sweep over checkpoints reads)."""
    from hydra.core.hydra_config import HydraConfig

    from walker_rl.checkpoint import CheckpointError

    try:
        config = load_config(EvalConfig, OmegaConf.to_container(cfg, resolve=True))
        from walker_rl.evaluation import evaluate

        summary = evaluate(config, HydraConfig.get().runtime.output_dir)
    except (ConfigError, CheckpointError) as error:
        fail(str(error), EXIT_CODES["bad_input"])
    return summary["mean_return"]


if __name__ == "__main__":
    # nothing is written until every episode has been played, so a Ctrl-C leaves no file
    run_entry_point(
        main,
        Path(__file__).resolve().parent.joinpath("conf", "eval"),
        EvalConfig,
        also=eval_output_dir_error,
    )
