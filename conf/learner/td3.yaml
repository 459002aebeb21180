# @package _global_
# The paper's TD3 learner: networks, loss and replay exactly as the paper describes them.
