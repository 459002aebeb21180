"""TorchRL's ``TD3Loss`` with an actor loss that evaluates only the critic it uses."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.objectives import TD3Loss


class FirstCriticTD3Loss(TD3Loss):
    """``TD3Loss`` whose actor loss runs the first critic alone, as TD3 prescribes.

    TorchRL's ``actor_loss`` evaluates every critic on the actor's actions and keeps the
    first critic's values; the other critics' forward and backward passes are wasted work
    (about 8% of an eager update here, docs/benchmarks.md). This one evaluates the first
    critic only. The loss and the actor's gradients are the same numbers: the discarded
    critics contributed exact zeros. The returned ``state_action_value_actor`` holds the
    first critic's values, shape ``[*batch]`` rather than ``[num_qvalue_nets, *batch]``.
    Everything else is ``TD3Loss``'s.

    Args:
        actor_network, qvalue_network, action_spec, and every other keyword: as for
            ``torchrl.objectives.TD3Loss`` (the critics, ``num_qvalue_nets`` of them, share
            ``qvalue_network``'s structure; ``policy_noise`` and ``noise_clip`` set the
            target smoothing).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl.data import Bounded
        >>> from torchrl.modules import MLP, ValueOperator
        >>> actor = TensorDictModule(
        ...     torch.nn.Sequential(MLP(3, 2, num_cells=[8]), torch.nn.Tanh()),
        ...     in_keys=["observation"], out_keys=["action"])
        >>> critic = ValueOperator(MLP(5, 1, num_cells=[8]), in_keys=["observation", "action"])
        >>> loss = FirstCriticTD3Loss(actor_network=actor, qvalue_network=critic,
        ...                           action_spec=Bounded(-1, 1, shape=(2,)))
        >>> value, info = loss.actor_loss(TensorDict({"observation": torch.randn(4, 3)}, [4]))
        >>> value.shape, info["state_action_value_actor"].shape
        (torch.Size([]), torch.Size([4]))
    """

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        weights = self._maybe_get_priority_weight(tensordict)
        value = self._first_critic_value(self._act(tensordict))
        loss_actor = self._reduce_loss(-value, tensordict=tensordict, weights=weights)
        self._clear_weakrefs(
            tensordict,
            "actor_network_params",
            "qvalue_network_params",
            "target_actor_network_params",
            "target_qvalue_network_params",
        )
        return loss_actor, {"state_action_value_actor": value.detach()}

    def _act(self, observations: TensorDictBase) -> TensorDictBase:
        """The online actor's actions for ``observations``, with gradients to the actor."""
        acting = observations.select(*self.actor_network.in_keys, strict=False)
        with self.actor_network_params.to_module(self.actor_network, preserve_module_state=False):
            return self.actor_network(acting)

    def _first_critic_value(self, acting: TensorDictBase) -> torch.Tensor:
        """The first critic's value of ``acting``'s actions, shape ``[*batch]``; its parameters
        are detached, so gradients reach the actions only."""
        scoring = acting.select(*self.qvalue_network.in_keys, strict=False)
        first_critic = self._cached_detach_qvalue_network_params[0]
        with first_critic.to_module(self.qvalue_network, preserve_module_state=False):
            scoring = self.qvalue_network(scoring)
        return scoring.get(self.tensor_keys.state_action_value).squeeze(-1)
