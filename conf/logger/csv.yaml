# Per-update losses and Q estimates in updates.csv beside episodes.csv.
backend: csv
update_every: 1000
