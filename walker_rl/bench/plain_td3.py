"""TD3's update in plain PyTorch, no framework: the benchmark's no-overhead reference.

The same maths as ``walker_rl.agent.TD3Agent.update`` (twin critics, clipped target-policy
noise, TD(0) targets cut at termination, delayed actor and soft target updates, fused Adam),
written the way the TD3 author's code writes it, so that the gap between the two is the
framework's overhead.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import torch
from torch import nn


def _mlp(sizes: Sequence[int], out_activation: nn.Module | None = None) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        layers.append(nn.Linear(n_in, n_out))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    if out_activation is not None:
        layers.append(out_activation)
    return nn.Sequential(*layers)


class PlainTD3:
    """TD3 networks and their update on plain tensors.

    Args:
        observation_size: length of an observation vector.
        action_size: length of an action vector (actions lie in [-1, 1]).
        hidden_sizes: hidden layer widths of every network.
        lr, gamma, tau, policy_noise, noise_clip, policy_delay: TD3's hyperparameters.
        device: where the networks live (the batches passed to ``update`` must be there too).

    Examples:
        >>> import torch
        >>> td3 = PlainTD3(24, 4, [64, 64])
        >>> batch = [torch.randn(32, 24), torch.rand(32, 4) * 2 - 1, torch.randn(32, 1),
        ...          torch.randn(32, 24), torch.zeros(32, 1)]
        >>> td3.update(*batch).shape
        torch.Size([])
    """

    def __init__(
        self,
        observation_size: int,
        action_size: int,
        hidden_sizes: Sequence[int],
        lr: float = 1e-3,
        gamma: float = 0.99,
        tau: float = 0.005,
        policy_noise: float = 0.2,
        noise_clip: float = 0.5,
        policy_delay: int = 2,
        device: str | torch.device = "cpu",
    ) -> None:
        self.actor = _mlp([observation_size, *hidden_sizes, action_size], nn.Tanh()).to(device)
        self.critics = nn.ModuleList(
            _mlp([observation_size + action_size, *hidden_sizes, 1]) for _ in range(2)
        ).to(device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critics_target = copy.deepcopy(self.critics).requires_grad_(False)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=lr, fused=True)
        self.critic_optimizer = torch.optim.Adam(self.critics.parameters(), lr=lr, fused=True)
        self.gamma, self.tau = gamma, tau
        self.policy_noise, self.noise_clip, self.policy_delay = (
            policy_noise,
            noise_clip,
            policy_delay,
        )
        self.num_updates = 0

    def update(
        self,
        observation: torch.Tensor,
        action: torch.Tensor,
        reward: torch.Tensor,
        next_observation: torch.Tensor,
        terminated: torch.Tensor,
    ) -> torch.Tensor:
        """One TD3 gradient step; returns the critic loss."""
        with torch.no_grad():
            noise = (torch.randn_like(action) * self.policy_noise).clamp(
                -self.noise_clip, self.noise_clip
            )
            next_action = (self.actor_target(next_observation) + noise).clamp(-1.0, 1.0)
            next_input = torch.cat([next_observation, next_action], dim=-1)
            next_q = torch.min(
                self.critics_target[0](next_input), self.critics_target[1](next_input)
            )
            target = reward + self.gamma * (1.0 - terminated) * next_q
        current = torch.cat([observation, action], dim=-1)
        critic_loss = sum(((critic(current) - target) ** 2).mean() for critic in self.critics)
        self.critic_optimizer.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_optimizer.step()
        self.num_updates += 1

        if self.num_updates % self.policy_delay == 0:
            critic = self.critics[0]
            critic.requires_grad_(False)
            actor_loss = -critic(torch.cat([observation, self.actor(observation)], dim=-1)).mean()
            critic.requires_grad_(True)
            self.actor_optimizer.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_optimizer.step()
            with torch.no_grad():
                for online, target in (
                    (self.actor, self.actor_target),
                    (self.critics, self.critics_target),
                ):
                    torch._foreach_lerp_(
                        list(target.parameters()), list(online.parameters()), self.tau
                    )
        return critic_loss.detach()
