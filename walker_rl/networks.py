"""Actor and critic networks (paper fig. 1) and the Xavier re-initialisation of section 1.5."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import MLP, ValueOperator


def make_actor(
    observation_size: int, action_size: int, hidden_sizes: Sequence[int], device: str = "cpu"
) -> TensorDictModule:
    """Deterministic policy ``observation -> action`` in [-1, 1]: ReLU hidden layers, tanh out."""
    net = nn.Sequential(
        MLP(
            in_features=observation_size,
            out_features=action_size,
            num_cells=list(hidden_sizes),
            activation_class=nn.ReLU,
            device=device,
        ),
        nn.Tanh(),
    )
    return TensorDictModule(net, in_keys=["observation"], out_keys=["action"])


def make_critic(
    observation_size: int, action_size: int, hidden_sizes: Sequence[int], device: str = "cpu"
) -> ValueOperator:
    """Q-network ``(observation, action) -> state_action_value``, linear output.

    TD3Loss makes the twin critics by copying this one's parameters twice.
    """
    net = MLP(
        in_features=observation_size + action_size,
        out_features=1,
        num_cells=list(hidden_sizes),
        activation_class=nn.ReLU,
        device=device,
    )
    return ValueOperator(net, in_keys=["observation", "action"])


@torch.no_grad()
def xavier_reinit_(module: nn.Module) -> nn.Module:
    """Redraws every ``nn.Linear`` in ``module``: Xavier-uniform weights, zero biases. In place."""
    for layer in module.modules():
        if isinstance(layer, nn.Linear):
            nn.init.xavier_uniform_(layer.weight)
            if layer.bias is not None:
                layer.bias.zero_()
    return module
