#!/bin/sh
# The runs of docs/ekf.md's measured table: the tuned paper controller on the noisy spiral
# (configs/tuned/spiral_{none,constant,random}.yaml) with estimator.kind=ekf, seeds 100-119,
# each run kept (log.h5) under results/ekf/<stem>[_meas]/s<seed>/ (and the tuned ESKF for
# context under <stem>_eskf/); then tools/ekf_table.py.
#   OPENBLAS_NUM_THREADS=1 sh tools/ekf_runs.sh [PYTHON]
PY=${1:-.venv/bin/python}
for stem in spiral_none spiral_constant spiral_random; do
  for seed in $(seq 100 119); do
    "$PY" -c "from rovtrack.cli import app; app()" run "configs/tuned/$stem.yaml" \
      --out "results/ekf/$stem/s$seed" --set estimator.kind=ekf --set "seed=$seed" --quiet
    "$PY" -c "from rovtrack.cli import app; app()" run "configs/tuned/$stem.yaml" \
      --out "results/ekf/${stem}_meas/s$seed" --set estimator.kind=ekf \
      --set estimator.initial=measurement --set "seed=$seed" --quiet
    # context: the tuned scenario's own estimator (the paper's ESKF, tuned: docs/tuned.md)
    "$PY" -c "from rovtrack.cli import app; app()" run "configs/tuned/$stem.yaml" \
      --out "results/ekf/${stem}_eskf/s$seed" --set "seed=$seed" --quiet
  done
done
