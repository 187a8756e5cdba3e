# PEER (a baseline, not the paper's controller and not the improved one): the improved scenario
# ../improved/spiral_random.yaml (spiral, random current, the paper's measurement noise; estimator mhe, seeds, plant and reference
# unchanged) with controller.kind dompc: do-mpc's nonlinear MPC (IPOPT through CasADi) on the plant's own RK4 step,
# with the improved file's cost, horizon and h bounds (rovtrack/control/dompc.py, docs/peers.md).
# Needs the optional extra: pip install -e '.[dompc]'.
extends: ../improved/spiral_random.yaml
name: dompc_spiral_random
description: "peer: dompc + mhe, spiral, random current, with measurement noise"
provenance:
  label: peer
  changes: >-
    controller.kind mpc -> dompc (do-mpc NMPC, IPOPT, the plant's RK4 step as a discrete model, ltv_mpc's cost of
    ../improved/spiral_random.yaml: pose and velocity weights, increments relative to the feed-forward, Riccati
    terminal cost, its h bounds; attitude_limit soft); estimator eskf -> mhe (as ../improved/spiral_random.yaml: window 20).
controller:
  kind: dompc
  horizon: 10  # [steps]
  Q_pose: [1.0e+7, 1.0e+7, 1.0e+7, 1.0e+6, 1.0e+6, 1.0e+7]  # [1/m^2, 1/rad^2], as ../improved/spiral_random.yaml (position 1e7)
  Q_vel: [1.0e+4, 1.0e+4, 1.0e+4, 1.0e+7, 1.0e+7, 1.0e+7]  # [1/(m/s)^2, 1/(rad/s)^2], as ../improved/spiral_random.yaml (rates 1e7)
  R_h: [1.0e-02, 1.0e-02, 1.0e-02, 1.0e-02, 1.0e-02, 1.0e-02]  # [1/N^2, 1/(N m)^2]
  terminal: riccati
  terminal_R_scale: 100  # [-]
  h_max: [1500, 1500, 1500, 750, 750, 750]  # [N, N m]
  attitude_limit: null  # [rad] (soft in dompc)
