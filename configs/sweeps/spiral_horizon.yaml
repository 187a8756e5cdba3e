# Prediction horizon N against the current on the TUNED noisy spiral (configs/tuned/, not the
# paper's settings: its literal scenarios all diverge), four seeds per point:
#   rovtrack sweep configs/sweeps/spiral_horizon.yaml [--workers 2] [--executor dask]
# 3 x 2 x 4 = 24 runs -> results/sweeps/spiral_horizon/{metrics.csv, summary.csv, err_mean.png}
# `base` is relative to this file (like `extends:` in a scenario).
base: ../tuned/spiral_random.yaml
description: "tuned noisy spiral: horizon N against the current kind, 4 seeds"
fixed:
  sim.duration: 200.0
  metrics.t_start: 30.0
grid:
  mpc.horizon: [10, 20, 30]
  current.kind: [none, constant]
  seed: [0, 1, 2, 3]
