"""TorchRL's ``SoftUpdate`` as one fused ``lerp`` over all target tensors."""

from __future__ import annotations

import torch
from torchrl.objectives import SoftUpdate


class ForeachSoftUpdate(SoftUpdate):
    """``SoftUpdate`` whose ``step`` is a single ``torch._foreach_lerp_`` call.

    ``target <- target + tau * (online - target)`` for every target parameter, with
    ``tau = 1 - eps``, as ``SoftUpdate.step`` computes it (the same ``lerp``, so the same
    numbers). ``SoftUpdate`` walks the loss's TensorDicts at every step, which costs about 0.7
    ms for TD3's networks here, several times the arithmetic; this one collects the tensor
    lists at its first step and reuses them. That relies on the parameters being updated in
    place, as optimisers and ``load_state_dict`` do; a loss whose parameter tensors are
    replaced needs a new updater. Arguments are ``SoftUpdate``'s.

    Examples:
        >>> import torch
        >>> from torchrl.modules import MLP, ValueOperator
        >>> from torchrl.objectives import DQNLoss
        >>> loss = DQNLoss(ValueOperator(MLP(3, 2, num_cells=[4]), in_keys=["observation"]),
        ...                action_space="one-hot", delay_value=True)
        >>> updater = ForeachSoftUpdate(loss, tau=0.5)
        >>> with torch.no_grad():
        ...     _ = loss.value_network_params.apply_(lambda p: p.fill_(1.0))
        ...     _ = loss.target_value_network_params.apply_(lambda p: p.fill_(0.0))
        >>> updater.step()
        >>> loss.target_value_network_params.flatten_keys()["module.0.bias"]
        tensor([0.5000, 0.5000, 0.5000, 0.5000])
    """

    _targets_and_sources: tuple[list[torch.Tensor], list[torch.Tensor]] | None = None

    def step(self) -> None:
        if self._targets_and_sources is None:
            if not self.initialized:
                raise RuntimeError(f"{type(self).__name__}.init_() must run before step()")
            targets, sources = [], []
            for key, source in self._sources.items():
                target = self._targets.get(f"target_{key}")
                for name, value in source.items(True, True):
                    targets.append(target.get(name).data)
                    sources.append(value.data)
            self._targets_and_sources = targets, sources
        targets, sources = self._targets_and_sources
        torch._foreach_lerp_(targets, sources, 1.0 - self.eps)
