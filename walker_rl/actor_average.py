"""``ActorAverage``: an exponential moving average of the actor's weights.

The collector can act with one (``agent.acting_average_frames``), and ``best.pt``'s
candidates can be one (``agent.candidate_average_frames``).
"""

from __future__ import annotations

import copy

import torch
from tensordict.nn import TensorDictModule


class ActorAverage:
    """An exponential moving average of an actor's weights (Polyak averaging of the policy).

    Near the first walks the actor's fall rate swings from one episode's weights to the
    next (docs/results.md: consecutive ``best.pt`` candidates walking 20 of 20 evaluation
    episodes and falling in 4), because every gradient step moves it. An average of the
    recent weights does not follow one step's swing: as the collecting policy it plays
    steadier episodes (TD3 learns off-policy, so its updates do not care which policy
    collected the data), and as ``best.pt``'s candidate it is the actor of the last stretch
    of updates rather than of the last one.

    ``step(fraction)`` moves the average that fraction of the way to the actor's current
    weights; ``reset()`` copies them (after a re-initialisation, and at the start).

    Args:
        actor: the online actor, whose weights the optimiser changes in place.

    Examples:
        >>> import torch
        >>> from walker_rl.networks import make_actor
        >>> actor = make_actor(24, 4, [8])
        >>> average = ActorAverage(actor)
        >>> with torch.no_grad():
        ...     _ = [p.add_(1.0) for p in actor.parameters()]
        >>> average.step(0.25)
        >>> first = next(actor.parameters())
        >>> bool(torch.allclose(next(average.module.parameters()), first - 0.75))
        True
    """

    def __init__(self, actor: TensorDictModule) -> None:
        self.module = copy.deepcopy(actor).requires_grad_(False)
        self._online = list(actor.parameters())
        self._average = list(self.module.parameters())

    @torch.no_grad()
    def step(self, fraction: float) -> None:
        torch._foreach_lerp_(self._average, self._online, fraction)

    @torch.no_grad()
    def reset(self) -> None:
        torch._foreach_copy_(self._average, self._online)

    def state_dict(self) -> dict:
        return self.module.state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.module.load_state_dict(state)


def average_fraction(frames: int, updates_per_frame: float, policy_delay: int) -> float:
    """The fraction per actor update that averages over about ``frames`` env steps.

    Examples:
        >>> average_fraction(1000, updates_per_frame=4, policy_delay=2)  # 2 actor updates/frame
        0.0005
    """
    return min(1.0, policy_delay / (frames * updates_per_frame))
