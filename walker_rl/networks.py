"""Actor and critic networks (paper fig. 1) and the Xavier re-initialisation of section 1.5."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import MLP, ValueOperator


def mlp(
    in_features: int,
    out_features: int,
    hidden_sizes: Sequence[int],
    layer_norm: bool,
    device: str | torch.device,
) -> MLP:
    """ReLU hidden layers; with ``layer_norm`` each hidden layer is Linear -> LayerNorm -> ReLU."""
    norm = (
        {"norm_class": nn.LayerNorm, "norm_kwargs": [{"normalized_shape": h} for h in hidden_sizes]}
        if layer_norm
        else {}
    )
    return MLP(
        in_features=in_features,
        out_features=out_features,
        num_cells=list(hidden_sizes),
        activation_class=nn.ReLU,
        device=device,
        **norm,
    )


def make_actor(
    observation_size: int,
    action_size: int,
    hidden_sizes: Sequence[int],
    device: str | torch.device = "cpu",
    layer_norm: bool = False,
) -> TensorDictModule:
    """Deterministic policy ``observation -> action`` in [-1, 1]: ReLU hidden layers, tanh out."""
    net = nn.Sequential(
        mlp(observation_size, action_size, hidden_sizes, layer_norm, device), nn.Tanh()
    )
    return TensorDictModule(net, in_keys=["observation"], out_keys=["action"])


def make_critic(
    observation_size: int,
    action_size: int,
    hidden_sizes: Sequence[int],
    device: str | torch.device = "cpu",
    layer_norm: bool = False,
) -> ValueOperator:
    """Q-network ``(observation, action) -> state_action_value``, linear output.

    With ``layer_norm`` every hidden layer is normalised before its ReLU, which bounds the
    features the output layer sees and so how far the actor can push the critic's values
    off the data (Ball et al. 2023, Nauman et al. 2024). TD3Loss makes the twin critics by
    copying this one's parameters twice.
    """
    net = mlp(observation_size + action_size, 1, hidden_sizes, layer_norm, device)
    return ValueOperator(net, in_keys=["observation", "action"])


@torch.no_grad()
def xavier_reinit_(module: nn.Module) -> nn.Module:
    """Redraws every ``nn.Linear`` in ``module``: Xavier-uniform weights, zero biases. In place.

    LayerNorms, if any, go back to their initial unit scale and zero shift.
    """
    for layer in module.modules():
        if isinstance(layer, nn.Linear):
            nn.init.xavier_uniform_(layer.weight)
            if layer.bias is not None:
                layer.bias.zero_()
        elif isinstance(layer, nn.LayerNorm):
            layer.reset_parameters()
    return module
