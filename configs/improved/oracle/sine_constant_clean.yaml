# ORACLE (a reference point, not a result: the controller sees the true state and current).
# ../sine_constant_clean.yaml with estimator.kind ideal: what the ltv_mpc controller itself achieves.
extends: ../sine_constant_clean.yaml
name: improved_oracle_sine_constant_clean
description: "improved controller (ltv_mpc) with the ideal estimator (oracle), sine, constant current, without measurement noise"
provenance:
  label: improved
  changes: >-
    as ../sine_constant_clean.yaml, with estimator.kind ideal (the true state and current: an oracle).
estimator:
  kind: ideal
