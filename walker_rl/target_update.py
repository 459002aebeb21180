"""TorchRL's ``SoftUpdate`` as one fused ``lerp`` over all target tensors."""

from __future__ import annotations

import warnings

import torch
from torchrl.objectives import LossModule, SoftUpdate


class ForeachSoftUpdate(SoftUpdate):
    """``SoftUpdate`` whose ``step`` is a single ``torch._foreach_lerp_`` call.

    ``target <- target + tau * (online - target)`` for every target parameter, with
    ``tau = 1 - eps``, as ``SoftUpdate.step`` computes it (the same ``lerp``, so the same
    numbers). ``SoftUpdate`` walks the loss's TensorDicts at every step, which costs about 0.7
    ms for TD3's networks here, several times the arithmetic; this one collects the tensor
    lists at its first step after ``init_()`` and reuses them. That relies on the parameters
    being updated in place, as optimisers, ``load_state_dict`` and ``xavier_reinit_`` do;
    after anything that replaces them (``loss.to(...)``, ``loss.double()``), call ``init_()``
    again or make a new updater. Arguments are ``SoftUpdate``'s.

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

    def init_(self) -> None:
        super().init_()
        self._targets_and_sources = None

    def step(self) -> None:
        if self._targets_and_sources is None:
            if not self.initialized:
                raise RuntimeError(f"{type(self).__name__}.init_() must run before step()")
            for name in self._target_names:  # as SoftUpdate.step: builds lazy target params
                getattr(self.loss_module, name)
            targets, sources = [], []
            for key, source in self._sources.items():
                target = self._targets.get(f"target_{key}")
                for name, value in source.items(True, True):
                    targets.append(target.get(name).data)
                    sources.append(value.data)
            self._targets_and_sources = targets, sources
        targets, sources = self._targets_and_sources
        torch._foreach_lerp_(targets, sources, 1.0 - self.eps)


def make_soft_update(
    loss: LossModule, tau: float, updater: type[SoftUpdate] = ForeachSoftUpdate
) -> SoftUpdate:
    """``updater(loss, tau=tau)``, without ``SoftUpdate``'s warning for tau > 0.5 (the paper's)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return updater(loss, tau=tau)
