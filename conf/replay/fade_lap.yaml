# @package _global_
# walker_rl.replay.PrioritizedFadeSampler: the paper's fade weight of an item's age times its
# LAP priority max(|TD error|, 1) ** 0.4, with LAP's Huber critic loss (also sets
# agent.critic_loss).
replay:
  sampler: fade_lap
  fade: 7.0
  priority_alpha: 0.4
  priority_floor: 1.0
agent:
  critic_loss: huber
