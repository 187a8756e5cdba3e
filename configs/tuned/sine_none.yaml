# TUNED (not the paper's settings) -- BEST HONEST ATTEMPT, NOT WORKING: the paper's sine (eq 79)
# with no current and the measurement noise F = diag(0.4, 0.3, 0.3, 0.2, 0.4, 0.3).
# Honest controller: mpc.noise_in_cost = false (PAPER_NOTES 11). Extends ../sine_none.yaml.
# Bounds: the sine is infeasible under the paper's h bounds (PAPER_NOTES 20; rovtrack.feasibility):
# along eq 79 the sway force must change by up to 1,036 N per 0.5 s step (1,169 N with the
# constant current) against |h_y| <= 300 N (ratio 3.5-3.9), and the yaw moment by 171-222 N m
# per step against 150 N m (ratio 1.1-1.5). h_max is therefore scaled by 5 on every axis:
# [1500, 1500, 1500, 750, 750, 750] (1.28x the peak sway need; the extra moment margin is for the
# Munk moments of the 8.7 m start at up to 2.7 m/s: with 300 N m even the ideal-estimator loop
# tumbles).
# Controller as in the tuned clean sine; estimator as in the tuned noisy spiral (R0 = F^2, theta0 =
# 1e-3, linear current only, Q2 = 1e-6, EKF form). This loop still loses attitude (from about
# 15-25 s on) and diverges or tumbles (docs/tuned.md): no setting tried (about 20: weights, horizon, moment
# bounds, R0, Q2, theta0, q_k) keeps the honest loop stable at 2.7 m/s with 0.2-0.4 rad of attitude
# noise, nor with a quarter of that noise.
extends: ../sine_none.yaml
name: tuned_sine_none
description: "tuned, sine, none current, with measurement noise"
provenance:
  label: tuned
  changes: >-
    mpc.noise_in_cost true -> false (honest); mpc.h_max x5 -> [1500,1500,1500,750,750,750]
    (PAPER_NOTES 20); mpc.Q_y [1,...] -> [1e5,1e5,1e5,1e8,1e8,1e8], Q_u I, horizon 10 -> 20;
    estimator.R0 9e-4 -> F^2, theta0 1e-6 -> 1e-3, q_k 1e-3 -> [4e-10,4e-10,4e-10,0,0,0], Q2
    9e-4 -> 1e-6, linearisation coefficient -> jacobian. Best honest attempt: still diverges
    (docs/tuned.md).
mpc:
  h_max: [1500, 1500, 1500, 750, 750, 750]                # paper: [300, 300, 300, 150, 150, 150]
  Q_y: [1.0e+5, 1.0e+5, 1.0e+5, 1.0e+8, 1.0e+8, 1.0e+8]   # paper: I
  Q_u: [1, 1, 1, 1, 1, 1]                                 # paper: I (unchanged)
  horizon: 20                                             # paper: 10
  noise_in_cost: false                                    # paper scenario: true (oracle)
estimator:
  R0: [0.16, 0.09, 0.09, 0.04, 0.16, 0.09]                # F^2; paper: 9e-4
  theta0: 1.0e-3                                          # paper: 1e-6
  q_k: [4.0e-10, 4.0e-10, 4.0e-10, 0.0, 0.0, 0.0]         # paper: 1e-3 (all six)
  Q2: 1.0e-6                                              # paper: 9e-4
  linearisation: jacobian                                 # paper: coefficient (eq 33)
