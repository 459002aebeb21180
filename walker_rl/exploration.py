"""Exploration noise: TD3's Gaussian noise per step, or colored (pink by default) noise per
episode."""

from __future__ import annotations

import numpy as np
import torch
from colorednoise import powerlaw_psd_gaussian
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import TensorSpec
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import AdditiveGaussianModule

from walker_rl.config import EXPLORATION_NOISES

# one sequence per episode, longer than any: BipedalWalker-v3 stops at 1600 steps on both
# terrains (2000, hardcore's old limit, is kept so that colored-noise runs replay)
EPISODE_STEPS = 2000


class ColoredNoiseModule(TensorDictModuleBase):
    """Adds ``sigma`` times colored Gaussian noise to the action, one sequence per episode.

    Gaussian noise drawn afresh at every step (TD3's) makes the legs jitter; colored noise with
    a power spectrum ``1 / f ** exponent`` keeps part of each step's noise in the next ones, so
    the walker tries whole movements. ``exponent=1`` is pink noise, which Eberhard et al. (2023,
    "Pink Noise Is All You Need", ICLR) found the best default for off-policy continuous
    control; 0 is white noise (i.i.d., like TD3's), 2 red noise (a random walk, close to
    Ornstein-Uhlenbeck). On BipedalWalker's normal terrain pink noise delayed learning
    against Gaussian noise (docs/results.md), so ``agent.exploration_noise`` stays
    ``gaussian`` by default.

    Each action dimension gets its own unit-variance sequence of ``sequence_length`` steps
    (drawn by the ``colorednoise`` package, which the paper's own ``pink-noise-rl`` builds
    on), drawn when the env's ``step_count`` is 0, i.e. at the start of every episode, and
    again if an episode outlasts it. The sequence's random seed comes from torch's generator,
    so ``torch.manual_seed`` (and the RNG state that checkpoints save) fixes the noise as it
    does TD3's.

    Like TorchRL's ``AdditiveGaussianModule``, it adds noise only when the exploration type is
    ``RANDOM`` (or unset), keeps ``sigma`` as a 0-dim buffer to be changed in place by
    schedules, and projects the noisy action into ``spec``. It reads ``step_count``
    (TorchRL's ``StepCounter`` transform) from an unbatched tensordict: one env.

    Args:
        spec: the action spec; noisy actions are projected into it.
        sigma: the noise's standard deviation.
        exponent: the power-law exponent of the noise's spectrum (1: pink).
        sequence_length: steps of noise drawn at once, at least an episode's time limit.
        action_key: where the action is read and written.
        step_count_key: the steps taken in the current episode, before this one.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> spec = Bounded(-1.0, 1.0, shape=(4,))
        >>> noise = ColoredNoiseModule(spec, sigma=0.2)
        >>> _ = torch.manual_seed(0)
        >>> actions = [noise(TensorDict(action=torch.zeros(4), step_count=torch.tensor([t])))
        ...            ["action"] for t in range(3)]
        >>> torch.stack(actions).shape, bool(torch.stack(actions).abs().max() <= 1.0)
        (torch.Size([3, 4]), True)
    """

    def __init__(
        self,
        spec: TensorSpec,
        sigma: float,
        exponent: float = 1.0,
        sequence_length: int = EPISODE_STEPS,
        action_key: str = "action",
        step_count_key: str = "step_count",
    ) -> None:
        if sequence_length < 2:
            raise ValueError(f"sequence_length={sequence_length}: must be >= 2")
        self.in_keys = [action_key, step_count_key]
        self.out_keys = [action_key]
        super().__init__()
        self.action_key, self.step_count_key = action_key, step_count_key
        self.spec = spec
        self.exponent = float(exponent)
        self.sequence_length = int(sequence_length)
        self.register_buffer("sigma", torch.tensor(float(sigma)))
        self._sequence: torch.Tensor | None = None  # [sequence_length, action size]
        self._first_step = 0  # the episode step of the sequence's first row

    def _draw(self, step: int) -> None:
        seed = int(torch.randint(0, 2**62, ()).item())
        action_size = self.spec.shape[-1]
        rng = np.random.default_rng(seed)
        sequence = powerlaw_psd_gaussian(
            self.exponent, (action_size, self.sequence_length), random_state=rng
        )
        self._sequence = torch.as_tensor(sequence.T, dtype=torch.float32, device=self.sigma.device)
        self._first_step = step

    def noise_at(self, step: int) -> torch.Tensor:
        """The unit-variance noise of episode step ``step`` (a new sequence where it starts)."""
        if (
            step == 0
            or self._sequence is None
            or not 0 <= step - self._first_step < self.sequence_length
        ):
            self._draw(step)
        return self._sequence[step - self._first_step]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if exploration_type() not in (ExplorationType.RANDOM, None):
            return tensordict
        if tensordict.batch_dims:
            raise ValueError(
                f"ColoredNoiseModule: batch_size={list(tensordict.batch_size)}: needs one "
                "unbatched env step at a time"
            )
        action = tensordict.get(self.action_key)
        step = int(tensordict.get(self.step_count_key).reshape(-1)[0])
        noise = self.noise_at(step)  # on sigma's device, which .to(device) moves
        tensordict.set(self.action_key, self.spec.project(action + self.sigma * noise))
        return tensordict


def make_exploration_noise(
    kind: str,
    action_spec: TensorSpec,
    sigma: float,
    exponent: float,
    device: torch.device,
) -> AdditiveGaussianModule | ColoredNoiseModule:
    """The noise ``kind`` names (``agent.exploration_noise``): ``gaussian``, TorchRL's
    ``AdditiveGaussianModule`` drawn afresh every step, or ``colored``, a
    ``ColoredNoiseModule`` of spectrum exponent ``exponent``; either of std ``sigma``, kept as
    a 0-dim ``sigma`` buffer that schedules change in place."""
    if kind not in EXPLORATION_NOISES:
        raise ValueError(f"kind={kind!r}: must be one of {', '.join(EXPLORATION_NOISES)}")
    if kind == "colored":
        return ColoredNoiseModule(action_spec, sigma, exponent).to(device)
    return AdditiveGaussianModule(
        spec=action_spec,
        sigma_init=sigma,
        sigma_end=sigma,
        annealing_num_steps=1,
        device=device,
    )
