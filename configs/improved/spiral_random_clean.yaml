# IMPROVED (not the paper's controller): the paper's spiral (eq 80) with the random current, no measurement noise,
# tracked by controller.kind ltv_mpc (rovtrack/control/ltv/, docs/improved.md): the paper's increment MPC on the
# plant's exact RK4 discretisation, linearised along a rolled-out nominal, pose + velocity cost, Riccati terminal
# cost, inverse-dynamics feed-forward. Extends the literal scenario ../spiral_random_clean.yaml: plant, vehicle,
# current, noise, reference, initial state and the h bounds (the paper's) are literal.
# Estimator: the tuned ESKF of ../tuned/spiral_random_clean.yaml (a placeholder: it will be replaced by the ekf
# estimator; its Euler model biases the velocity estimate by ~dt/2 x acceleration, which limits this file to
# millimetres). The controller alone, with the true state: oracle/spiral_random_clean.yaml.
extends: ../spiral_random_clean.yaml
name: improved_spiral_random_clean
description: "improved (ltv_mpc + tuned ESKF), spiral, random current, without measurement noise"
provenance:
  label: improved
  changes: >-
    controller.kind mpc -> ltv_mpc (exact RK4 prediction, RTI linearisation, pose and velocity cost, Riccati
    terminal cost, feed-forward, attitude_limit 0.3 rad; the paper's h bounds [300,300,300,150,150,150]); estimator: the tuned ESKF
    of configs/tuned (theta0 1e-6 -> 1, q_k 1e-3 -> 1e-6, Q2 9e-4 -> 1e-5), to be replaced by ekf.
controller:
  kind: ltv_mpc
  horizon: 10                                            # [steps], 5 s
  Q_pose: [1.0e+6, 1.0e+6, 1.0e+6, 1.0e+7, 1.0e+7, 1.0e+7]  # [1/m^2, 1/rad^2]
  Q_vel: [1.0e+4, 1.0e+4, 1.0e+4, 1.0e+5, 1.0e+5, 1.0e+5]   # [1/(m/s)^2, 1/(rad/s)^2]
  R_h: [1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2]     # [1/N^2, 1/(N m)^2], on h - (tau_ff increment)
  terminal: riccati
  terminal_R_scale: 100                                  # the DARE's input weight: 100 R_h = 1
  h_max: [300, 300, 300, 150, 150, 150]                  # the paper's (eq 51)
  attitude_limit: 0.3                                    # [rad], |phi|, |theta| on the predictions
estimator:
  kind: eskf
  theta0: 1.0                     # paper: 1e-6 (tuned)
  q_k: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6]   # paper: 1e-3 (tuned)
  Q2: 1.0e-5                      # paper: 9e-4 (tuned)
