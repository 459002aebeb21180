"""Actor and critic networks (paper fig. 1) and the Xavier re-initialisation of section 1.5."""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import MLP, ValueOperator

from walker_rl.config import HIDDEN_MATMUL_DTYPES

RESOLVED_DTYPES = tuple(d for d in HIDDEN_MATMUL_DTYPES if d != "auto")  # what mlp() builds


class BFloat16Linear(nn.Linear):
    """An ``nn.Linear`` whose matrix product runs in bfloat16; its parameters stay float32.

    The input and the weight are rounded to bfloat16 (8 bits of mantissa) for the product,
    which accumulates in float32 and is rounded to bfloat16 once more before it is cast back
    and the float32 bias is added; in the backward pass the gradients through the product
    are bfloat16 too, and reach the float32 weight and input cast to float32. Adam's state
    and its steps stay float32, and the ``state_dict`` is an ``nn.Linear``'s. On a CPU with
    bfloat16 instructions (AVX512-BF16, AMX) a 400 -> 300 product at batch 100, forward and
    backward, takes about a third of its float32 time (docs/benchmarks.md).

    Args: those of ``nn.Linear``.

    Example:
        >>> layer = BFloat16Linear(4, 3)
        >>> layer(torch.ones(2, 4)).dtype
        torch.float32
    """

    def forward(self, input: torch.Tensor) -> torch.Tensor:
        out = F.linear(input.to(torch.bfloat16), self.weight.to(torch.bfloat16)).to(input.dtype)
        return out if self.bias is None else out + self.bias


def mlp(
    in_features: int,
    out_features: int,
    hidden_sizes: Sequence[int],
    layer_norm: bool,
    device: str | torch.device,
    hidden_matmul_dtype: str = "float32",
) -> MLP:
    """ReLU hidden layers; with ``layer_norm`` each hidden layer is Linear -> LayerNorm -> ReLU.

    ``hidden_matmul_dtype`` is float32 or bfloat16 (``auto`` resolved by
    ``walker_rl.devices.resolve_hidden_matmul_dtype``): bfloat16 makes every Linear from one
    hidden layer to the next a ``BFloat16Linear``; the first (from the inputs) and the last
    (to the outputs) stay float32, so observations and actions enter, and actions and
    Q-values leave, through float32 products.
    """
    if hidden_matmul_dtype not in RESOLVED_DTYPES:
        raise ValueError(f"hidden_matmul_dtype={hidden_matmul_dtype!r}: one of {RESOLVED_DTYPES}")
    norm = (
        {"norm_class": nn.LayerNorm, "norm_kwargs": [{"normalized_shape": h} for h in hidden_sizes]}
        if layer_norm
        else {}
    )
    net = MLP(
        in_features=in_features,
        out_features=out_features,
        num_cells=list(hidden_sizes),
        activation_class=nn.ReLU,
        device=device,
        **norm,
    )
    if hidden_matmul_dtype == "bfloat16":
        linears = [i for i, layer in enumerate(net) if isinstance(layer, nn.Linear)]
        for i in linears[1:-1]:
            dense = net[i]
            net[i] = BFloat16Linear(dense.in_features, dense.out_features, device=device)
            net[i].load_state_dict(dense.state_dict())
    return net


def make_actor(
    observation_size: int,
    action_size: int,
    hidden_sizes: Sequence[int],
    device: str | torch.device = "cpu",
    layer_norm: bool = False,
    hidden_matmul_dtype: str = "float32",
) -> TensorDictModule:
    """Deterministic policy ``observation -> action`` in [-1, 1]: ReLU hidden layers, tanh out."""
    net = nn.Sequential(
        mlp(observation_size, action_size, hidden_sizes, layer_norm, device, hidden_matmul_dtype),
        nn.Tanh(),
    )
    return TensorDictModule(net, in_keys=["observation"], out_keys=["action"])


def make_critic(
    observation_size: int,
    action_size: int,
    hidden_sizes: Sequence[int],
    device: str | torch.device = "cpu",
    layer_norm: bool = False,
    hidden_matmul_dtype: str = "float32",
) -> ValueOperator:
    """Q-network ``(observation, action) -> state_action_value``, linear output.

    With ``layer_norm`` every hidden layer is normalised before its ReLU, which bounds the
    features the output layer sees and so how far the actor can push the critic's values
    off the data (Ball et al. 2023, Nauman et al. 2024). TD3Loss makes the twin critics by
    copying this one's parameters twice.
    """
    net = mlp(
        observation_size + action_size, 1, hidden_sizes, layer_norm, device, hidden_matmul_dtype
    )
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
