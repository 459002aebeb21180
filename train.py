"""Train TD3 on BipedalWalker-v3: ``python train.py [env=hardcore] [schedule=cosine] ...``."""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig, OmegaConf

from walker_rl.config import ConfigError, load_train_config, register_defaults

register_defaults()


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> float | None:
    from hydra.core.hydra_config import HydraConfig

    try:
        config = load_train_config(OmegaConf.to_container(cfg, resolve=True))
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
    from walker_rl.training import train

    run_dir = HydraConfig.get().runtime.output_dir
    with open(f"{run_dir}/config.yaml", "w") as file:
        file.write(OmegaConf.to_yaml(cfg, resolve=True))
    summary = train(config, run_dir)
    return summary.best_avg10


if __name__ == "__main__":
    main()
