"""Compose the Hydra configs of ``conf/`` from Python (tests, notebooks), as ``train.py`` would."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf

from walker_rl.config import TrainConfig
from walker_rl.config_loading import load_train_config, register_defaults

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


def compose_config(overrides: Sequence[str] = (), config_name: str = "config") -> DictConfig:
    """The config ``python train.py OVERRIDES`` would run with (Hydra's own keys dropped)."""
    register_defaults()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name=config_name, overrides=list(overrides))
    return cfg


def compose_train_config(overrides: Sequence[str] = ()) -> TrainConfig:
    """The typed, checked ``TrainConfig`` for ``python train.py OVERRIDES``."""
    return load_train_config(OmegaConf.to_container(compose_config(overrides), resolve=True))
