# Weights & Biases: config, every episode, losses every update_every updates.
# Offline (into the run directory) when not logged in; see wandb.* keys for mode and project.
backend: wandb
update_every: 1000
