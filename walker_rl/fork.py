"""TD3-FORK (Wei & Ying 2021, code ``honghaow/FORK``): TD3 with a forward-looking actor.

A system network ``f(s, a) -> s'`` and a reward network ``R(s, s', a) -> r`` learn from the
replay batches beside the critics. The actor then looks ``horizon`` model steps ahead from
each state ``s`` of its batch: with ``s_0 = s`` and ``s_{k+1} = clip(f(s_k, pi(s_k)))``,

    F = -mean[ sum_{k < horizon} gamma^k R(s_k, s_{k+1}, pi(s_k)) + gamma^horizon Q1(s_h, pi(s_h)) ]

and its loss is TD3's ``-mean Q1(s, pi(s))`` plus ``w * F``. As in the authors' code, the
predicted states are constants of the actor loss (gradients reach the actor through its
actions only), predictions are clipped to the range of observations seen so far, and the
FORK term is added only in updates whose system loss is below ``model_error_threshold``.
``adaptive_fork_weight`` is their adaptive weight, set after each episode.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictParams
from torchrl.objectives.utils import _cache_values

from walker_rl.losses import FirstCriticTD3Loss
from walker_rl.networks import mlp, xavier_reinit_

OBSERVATION, ACTION = "observation", "action"
NEXT_OBSERVATION = ("next", "observation")
PREDICTED_OBSERVATION = ("next", "predicted_observation")
PREDICTED_REWARD = ("next", "predicted_reward")

_PARAMS = (
    "actor_network_params",
    "qvalue_network_params",
    "target_actor_network_params",
    "target_qvalue_network_params",
    "system_network_params",
    "reward_network_params",
)


def make_system_network(
    observation_size: int,
    action_size: int,
    hidden_sizes: Sequence[int],
    device: str | torch.device = "cpu",
) -> TensorDictModule:
    """``(observation, action) -> ("next", "predicted_observation")``: ReLU hidden layers,
    linear output, Xavier-uniform weights (FORK's code initialises its system network so)."""
    net = mlp(observation_size + action_size, observation_size, hidden_sizes, False, device)
    return TensorDictModule(
        xavier_reinit_(net), in_keys=[OBSERVATION, ACTION], out_keys=[PREDICTED_OBSERVATION]
    )


def make_reward_network(
    observation_size: int,
    action_size: int,
    hidden_sizes: Sequence[int],
    device: str | torch.device = "cpu",
) -> TensorDictModule:
    """``(observation, next observation, action) -> ("next", "predicted_reward")``, linear out."""
    net = mlp(2 * observation_size + action_size, 1, hidden_sizes, False, device)
    return TensorDictModule(
        net, in_keys=[OBSERVATION, NEXT_OBSERVATION, ACTION], out_keys=[PREDICTED_REWARD]
    )


def adaptive_fork_weight(weight: float, average_return: float, weight_return: float) -> float:
    """FORK's adaptive weight ``weight * (1 - clip(average_return / weight_return, 0, 1))``.

    Examples:
        >>> adaptive_fork_weight(0.6, -100.0, 300.0), adaptive_fork_weight(0.6, 150.0, 300.0)
        (0.6, 0.3)
    """
    return weight * (1.0 - min(max(average_return / weight_return, 0.0), 1.0))


class ForkTD3Loss(FirstCriticTD3Loss):
    """TD3's loss with FORK's forward-looking actor loss and its two model networks' losses.

    ``value_loss`` is TD3's. ``model_loss`` trains the model networks: smooth L1 between the
    system network's next observation (clipped to the observations seen so far) and the
    stored one, plus the squared error of the reward network's reward; it also records the
    system loss, which opens or closes the gate of the FORK term. ``actor_loss`` is
    ``FirstCriticTD3Loss``'s plus ``fork_weight * F`` (the module docstring's ``F``) while the
    gate is open; with ``fork_weight`` 0 it is exactly ``TD3Loss``'s actor loss. Call
    ``model_loss`` before ``actor_loss`` on a batch, as ``forward`` does.

    ``fork_weight`` is a 0-dim buffer (``fill_`` it to change the weight, as the adaptive
    weight does); it, the observation range and the last system loss are in ``state_dict``.

    Args:
        system_network: ``make_system_network``'s module (its parameters are taken over).
        reward_network: ``make_reward_network``'s module.
        horizon: model steps looked ahead (>= 1); FORK's code uses 2.
        weight: the FORK term's weight at the start.
        model_error_threshold: the FORK term is added while the system loss is below this.
        **td3_arguments: ``TD3Loss``'s (actor and critic networks, action spec, noise, ...).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from walker_rl.networks import make_actor, make_critic
        >>> loss = ForkTD3Loss(
        ...     system_network=make_system_network(3, 2, [8]),
        ...     reward_network=make_reward_network(3, 2, [8]),
        ...     actor_network=make_actor(3, 2, [8]), qvalue_network=make_critic(3, 2, [8]),
        ...     action_spec=Bounded(-1, 1, shape=(2,)), model_error_threshold=10.0)
        >>> batch = TensorDict({"observation": torch.randn(4, 3), "action": torch.rand(4, 2),
        ...     "next": {"observation": torch.randn(4, 3), "reward": torch.randn(4, 1),
        ...              "done": torch.zeros(4, 1, dtype=torch.bool),
        ...              "terminated": torch.zeros(4, 1, dtype=torch.bool)}}, [4])
        >>> losses = loss(batch)
        >>> sorted(k for k in losses.keys() if k.startswith("loss"))
        ['loss_actor', 'loss_fork', 'loss_qvalue', 'loss_reward', 'loss_system']
        >>> losses["fork_weight"]  # the gate is open: the system loss is below 10
        tensor(0.6000)
    """

    # what convert_to_functional registers (TorchRL warns about names not declared here)
    system_network: TensorDictModule
    system_network_params: TensorDictParams
    target_system_network_params: TensorDictParams
    reward_network: TensorDictModule
    reward_network_params: TensorDictParams
    target_reward_network_params: TensorDictParams

    def __init__(
        self,
        *,
        system_network: TensorDictModule,
        reward_network: TensorDictModule,
        horizon: int = 2,
        weight: float = 0.6,
        model_error_threshold: float = 0.01,
        **td3_arguments: Any,
    ) -> None:
        super().__init__(**td3_arguments)
        if horizon < 1:
            raise ValueError(f"horizon={horizon}: must be >= 1")
        self.convert_to_functional(system_network, "system_network")
        self.convert_to_functional(reward_network, "reward_network")
        self.horizon = horizon
        self.model_error_threshold = model_error_threshold
        device = self.max_action.device
        self.register_buffer("fork_weight", torch.tensor(float(weight), device=device))
        # closed gate until the first model_loss; the range starts at 0, as in FORK's code
        self.register_buffer("model_error", torch.tensor(float("inf"), device=device))
        self.register_buffer("observation_low", torch.zeros((), device=device))
        self.register_buffer("observation_high", torch.zeros((), device=device))

    @property
    @_cache_values
    def _cached_detach_reward_network_params(self):
        return self.reward_network_params.detach()

    def _predict_observation(self, steps: TensorDictBase) -> torch.Tensor:
        """The system network's next observation of ``steps``, clipped to the range seen."""
        inputs = steps.select(*self.system_network.in_keys)
        with self.system_network_params.to_module(self.system_network, preserve_module_state=False):
            predicted = self.system_network(inputs).get(PREDICTED_OBSERVATION)
        return predicted.clamp(self.observation_low, self.observation_high)

    def model_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """``loss_system + loss_reward`` (each network's own, so one optimiser can take both)
        and ``{"loss_system": ..., "loss_reward": ...}``. Widens the observation range first."""
        weights = self._maybe_get_priority_weight(tensordict)
        observation = tensordict.get(OBSERVATION)
        next_observation = tensordict.get(NEXT_OBSERVATION)
        with torch.no_grad():
            low = torch.minimum(observation.min(), next_observation.min())
            high = torch.maximum(observation.max(), next_observation.max())
            self.observation_low.copy_(torch.minimum(self.observation_low, low))
            self.observation_high.copy_(torch.maximum(self.observation_high, high))
        predicted = self._predict_observation(tensordict)
        system_error = F.smooth_l1_loss(predicted, next_observation, reduction="none").mean(-1)
        loss_system = self._reduce_loss(system_error, tensordict=tensordict, weights=weights)
        inputs = tensordict.select(*self.reward_network.in_keys)
        with self.reward_network_params.to_module(self.reward_network, preserve_module_state=False):
            predicted_reward = self.reward_network(inputs).get(PREDICTED_REWARD)
        reward = tensordict.get(("next", self.tensor_keys.reward)).reshape(predicted_reward.shape)
        reward_error = (predicted_reward - reward).pow(2).squeeze(-1)
        loss_reward = self._reduce_loss(reward_error, tensordict=tensordict, weights=weights)
        self.model_error.copy_(loss_system.detach())
        self._clear_weakrefs(tensordict, *_PARAMS)
        return loss_system + loss_reward, {"loss_system": loss_system, "loss_reward": loss_reward}

    def _look_ahead(self, acting: TensorDictBase) -> torch.Tensor:
        """Per row, the model's discounted rewards over ``horizon`` steps from ``acting``'s
        states and actions, plus the discounted first-critic value of the last state."""
        gamma = self.value_estimator.gamma
        steps = acting.select(OBSERVATION, ACTION)
        total, discount = 0.0, 1.0
        for _ in range(self.horizon):
            with torch.no_grad():  # the predicted states are constants of the actor loss
                next_observation = self._predict_observation(steps)
            steps.set(NEXT_OBSERVATION, next_observation)
            with self._cached_detach_reward_network_params.to_module(
                self.reward_network, preserve_module_state=False
            ):
                reward = self.reward_network(steps.select(*self.reward_network.in_keys))
            total = total + discount * reward.get(PREDICTED_REWARD).squeeze(-1)
            discount = discount * gamma
            states = TensorDict({OBSERVATION: next_observation}, batch_size=acting.batch_size)
            steps = self._act(states).select(OBSERVATION, ACTION)
        return total + discount * self._first_critic_value(steps)

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """TD3's actor loss plus the gated, weighted FORK term; the info also holds
        ``loss_fork`` (F) and ``fork_weight`` (the weight applied: 0 with the gate closed)."""
        weights = self._maybe_get_priority_weight(tensordict)
        acting = self._act(tensordict)
        value = self._first_critic_value(acting)
        loss_td3 = self._reduce_loss(-value, tensordict=tensordict, weights=weights)
        loss_fork = self._reduce_loss(
            -self._look_ahead(acting), tensordict=tensordict, weights=weights
        )
        weight = self.fork_weight * (self.model_error < self.model_error_threshold)
        self._clear_weakrefs(tensordict, *_PARAMS)
        return loss_td3 + weight * loss_fork, {
            "state_action_value_actor": value.detach(),
            "loss_fork": loss_fork.detach(),
            "fork_weight": weight.detach(),
        }

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Every loss of one batch, the model's first (its system loss sets the gate); writes
        the rows' TD errors under the priority key, as ``TD3Loss.forward`` does. ``loss_fork``
        is detached (``loss_actor`` holds it), so the ``loss_*`` entries can be summed."""
        loss_model, model_info = self.model_loss(tensordict)
        loss_qvalue, value_info = self.value_loss(tensordict)
        loss_actor, actor_info = self.actor_loss(tensordict)
        tensordict.set(self.tensor_keys.priority, value_info.pop("td_error").detach().max(0)[0])
        return TensorDict(
            loss_actor=loss_actor,
            loss_qvalue=loss_qvalue,
            **model_info,
            **actor_info,
            **value_info,
        )
