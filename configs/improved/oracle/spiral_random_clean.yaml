# ORACLE (a reference point, not a result: the controller sees the true state and current).
# ../spiral_random_clean.yaml with estimator.kind ideal: what the ltv_mpc controller itself achieves.
extends: ../spiral_random_clean.yaml
name: improved_oracle_spiral_random_clean
description: "improved controller (ltv_mpc) with the ideal estimator (oracle), spiral, random current, without measurement noise"
provenance:
  label: improved
  changes: >-
    as ../spiral_random_clean.yaml, with estimator.kind ideal (the true state and current: an oracle).
estimator:
  kind: ideal
