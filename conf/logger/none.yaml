# No per-update metrics (episodes.csv, summary.json and checkpoints are still written).
backend: none
update_every: 1000
