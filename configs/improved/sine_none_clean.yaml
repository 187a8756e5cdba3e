# IMPROVED (not the paper's controller): the paper's sine (eq 79) with the none current, no measurement noise,
# tracked by controller.kind ltv_mpc (rovtrack/control/ltv/, docs/improved.md). Extends the literal scenario
# ../sine_none_clean.yaml: plant, vehicle, current, noise, reference and initial state are literal.
# Bounds: the sine is infeasible under the paper's h bounds (PAPER_NOTES 20: the sway force must change by up to
# 1,036-1,169 N per step against 300 N); h_max is 5x the paper's on every axis, as in configs/tuned (with the
# paper's X, Z, K, M bounds some random-current seeds tumble during the 8.7 m start). attitude_limit 0.3 rad: a
# hard bound on the predicted roll and pitch, a safety net for that start (inactive once tracking).
# Estimator: ekf (rovtrack/estimation/ekf.py, docs/ekf.md: the plant's exact step, filter form, its defaults;
# the measurement covariance is the floor R_floor since F = 0). The controller alone, with the true state:
# oracle/sine_none_clean.yaml.
# SQP: up to 10 linearise-and-solve passes per step (the default 3 stops the 8.7 m start's SQP before it converges:
# on seed 44 the transient then lasts past 30 s, err_mean 1.2e-3 m instead of 1.0e-4 m; tuned on seeds 0-49,
# docs/peers.md). Only transients take more than one pass (sqp_tol 100 N as by default); steady state is RTI.
extends: ../sine_none_clean.yaml
name: improved_sine_none_clean
description: "improved (ltv_mpc + ekf), sine, none current, without measurement noise"
provenance:
  label: improved
  changes: >-
    controller.kind mpc -> ltv_mpc (exact RK4 prediction, RTI linearisation, pose and velocity cost, Riccati
    terminal cost, feed-forward), h_max [300,300,300,150,150,150] -> [1500,1500,1500,750,750,750] (the sine is
    infeasible under the paper's bounds, PAPER_NOTES 20), attitude_limit 0.3 rad, sqp_iterations 3 -> 10 (the
    SQP of the 8.7 m start converged, as do-mpc's IPOPT does: docs/peers.md); estimator eskf -> ekf (the plant's
    exact step, filter form, default settings).
controller:
  kind: ltv_mpc
  horizon: 10                                            # [steps], 5 s
  Q_pose: [1.0e+6, 1.0e+6, 1.0e+6, 1.0e+7, 1.0e+7, 1.0e+7]  # [1/m^2, 1/rad^2]
  Q_vel: [1.0e+4, 1.0e+4, 1.0e+4, 1.0e+5, 1.0e+5, 1.0e+5]   # [1/(m/s)^2, 1/(rad/s)^2]
  R_h: [1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2]     # [1/N^2, 1/(N m)^2], on h - (tau_ff increment)
  terminal: riccati
  terminal_R_scale: 100                                  # the DARE's input weight: 100 R_h = 1
  h_max: [1500, 1500, 1500, 750, 750, 750]               # 5x the paper's [300, 300, 300, 150, 150, 150]
  attitude_limit: 0.3                                    # [rad], |phi|, |theta| on the predictions
  sqp_iterations: 10                                     # [-], passes per step; one in steady state (sqp_tol 100 N)
estimator:
  kind: ekf                                               # the plant's exact step, filter form (docs/ekf.md); defaults
