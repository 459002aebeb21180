# @package _global_
# walker_rl.replay.PrioritizedFadeSampler without fade: LAP (Fujimoto et al. 2020), item i
# drawn in proportion to max(|TD error|, 1) ** 0.4, with the Huber critic loss it is paired
# with (quadratic below an error of 1, linear above), so this group also sets agent.critic_loss.
replay:
  sampler: lap
  priority_alpha: 0.4
  priority_floor: 1.0
agent:
  critic_loss: huber
