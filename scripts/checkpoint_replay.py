"""Plays a training checkpoint as training played it: whole agent, noisy policy, run's seeds.

    python scripts/checkpoint_replay.py RUN_DIR [--checkpoint best.pt] [--episodes 111 112 113]

``eval.py`` rebuilds the actor alone and acts without noise on seeds 1000+. This restores the
whole ``TD3Agent`` from the checkpoint (online and target networks, optimisers), sets the
exploration noise to the checkpoint's ``sigma_a`` and plays the given training episodes on
the run's terrain (episode k starts from ``reset(seed=seed + k)``, as in training) with the
collector's noisy policy and with the actor alone, through ``eval.py``'s own
``run_episodes``. It prints each episode's raw return and length, beside what
``episodes.csv`` recorded for that episode when the run played it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from walker_rl.agent import TD3Agent, make_agent
from walker_rl.checkpoint import load_checkpoint
from walker_rl.envs import make_env
from walker_rl.evaluation import agent_config_of, run_episodes
from walker_rl.knobs import set_exploration_sigma
from walker_rl.run_log import read_episodes


class ObservationPolicy(nn.Module):
    """A TensorDict policy (the collector's: actor, then ``AdditiveGaussianModule``) as an
    observation-to-action network, which ``run_episodes`` steps the env with."""

    def __init__(self, policy: nn.Module) -> None:
        super().__init__()
        self.policy = policy

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.policy(TensorDict({"observation": observation}))["action"]


def agent_from_checkpoint(state: dict) -> tuple[TD3Agent, TensorDictModule]:
    """The whole agent a training checkpoint holds, its exploration noise at the checkpoint's
    ``sigma_a``, and the collector's noisy policy as a module ``run_episodes`` can play."""
    config = state["config"]
    action_spec = make_env(config["env"]["terrain"]).action_spec
    agent = make_agent(state["observation_size"], action_spec, agent_config_of(state))
    agent.load_state_dict(state["agent"])
    set_exploration_sigma(agent.exploration, state["knobs"]["sigma_a"])
    noisy_policy = TensorDictModule(
        ObservationPolicy(agent.exploration_policy), in_keys=["observation"], out_keys=["action"]
    )
    return agent, noisy_policy


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--checkpoint", default="best.pt")
    parser.add_argument("--episodes", type=int, nargs="+", default=[111, 112, 113])
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    state = load_checkpoint(args.run_dir / "checkpoints" / args.checkpoint)
    config, knobs = state["config"], state["knobs"]
    terrain = config["env"]["terrain"]
    agent, noisy_policy = agent_from_checkpoint(state)
    recorded = {int(row["episode"]): row for row in read_episodes(args.run_dir / "episodes.csv")}
    episodes_done, sigma = state["summary"]["episodes"], knobs["sigma_a"]
    print(f"{args.checkpoint}: after episode {episodes_done}, sigma_a {sigma:.3f}")
    print("| episode | recorded return (length) | noisy policy | actor alone |")
    print("|---|---|---|---|")
    seeds = [config["seed"] + episode for episode in args.episodes]
    noisy, _ = run_episodes(noisy_policy, terrain, seeds)
    alone, _ = run_episodes(agent.actor, terrain, seeds)
    for episode, with_noise, without in zip(args.episodes, noisy, alone, strict=True):
        row = recorded.get(episode)
        was = f"{row['return']:.1f} ({row['length']:.0f})" if row else "not played"
        played = [f"{r.episode_return:.1f} ({r.length})" for r in (with_noise, without)]
        print(f"| {episode} | {was} | {played[0]} | {played[1]} |")


if __name__ == "__main__":
    main()
