name: optuna
best_params:
  agent.lr: 0.002244177335187193
  agent.tau: 0.892855270774259
best_value: -78.88604000000001
