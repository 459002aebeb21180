"""Named setters for what may change while training runs.

Each knob sets one parameter on a live object, the way that object expects it changed, so a
schedule never needs to know where a value lives. A new scheduled parameter is a name in
``walker_rl.config.SCHEDULED_PARAMS``, its value rule in ``SCHEDULED_VALUE_CHECKS`` and a
``ScheduleConfig`` field, and here a setter in ``make_knobs`` and a reader in ``read_knobs``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from functools import partial

import torch
from torchrl.modules import AdditiveGaussianModule
from torchrl.objectives import SoftUpdate, TD3Loss

from walker_rl.agent import TD3Agent
from walker_rl.exploration import ColoredNoiseModule
from walker_rl.transforms import MinRewardClip

Knob = Callable[[float], None]


def set_learning_rate(optimizers: Iterable[torch.optim.Optimizer], value: float) -> None:
    for optimizer in optimizers:
        for group in optimizer.param_groups:
            group["lr"] = value


def set_tau(updater: SoftUpdate, value: float) -> None:
    # SoftUpdate keeps only eps = 1 - tau and reads it at every step
    updater.eps = 1.0 - value


def set_exploration_sigma(noise: AdditiveGaussianModule | ColoredNoiseModule, value: float) -> None:
    noise.sigma.fill_(value)


def set_target_noise(loss: TD3Loss, value: float) -> None:
    if isinstance(loss.policy_noise, torch.Tensor):  # compiled agents: change it in place
        loss.policy_noise.fill_(value)
    else:
        loss.policy_noise = value


def set_min_reward(clip: MinRewardClip, value: float) -> None:
    clip.min_reward = value


def set_batch_size(agent: TD3Agent, value: float) -> None:
    agent.batch_size = max(1, round(value))


def set_updates_per_frame(agent: TD3Agent, value: float) -> None:
    agent.updates_per_frame = value


def make_knobs(agent: TD3Agent, clip: MinRewardClip) -> dict[str, Knob]:
    """Every knob of a training run, by the parameter names of ``schedule`` configs."""
    return {
        "lr": partial(set_learning_rate, agent.optimizers),
        "tau": partial(set_tau, agent.target_updater),
        "sigma_a": partial(set_exploration_sigma, agent.exploration),
        "sigma_t": partial(set_target_noise, agent.loss),
        "min_reward": partial(set_min_reward, clip),
        "batch_size": partial(set_batch_size, agent),
        "updates_per_frame": partial(set_updates_per_frame, agent),
    }


def read_knobs(agent: TD3Agent, clip: MinRewardClip) -> dict[str, float]:
    """The current value behind every knob, read back from the live objects (for logs)."""
    return {
        "lr": agent.critic_optimizer.param_groups[0]["lr"],
        "tau": 1.0 - agent.target_updater.eps,
        "sigma_a": float(agent.exploration.sigma),
        "sigma_t": float(agent.loss.policy_noise),
        "min_reward": clip.min_reward,
        "batch_size": agent.batch_size,
        "updates_per_frame": agent.updates_per_frame,
    }
