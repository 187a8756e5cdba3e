# TUNED (not the paper's settings): the paper's sine (eq 79) with the random current, no measurement noise.
# Extends the literal scenario ../sine_random_clean.yaml.
# Bounds: the sine is infeasible under the paper's h bounds (PAPER_NOTES 20; rovtrack.feasibility):
# along eq 79 the sway force must change by up to 1,036 N per 0.5 s step (1,169 N with the
# constant current) against |h_y| <= 300 N (ratio 3.5-3.9), and the yaw moment by 171-222 N m
# per step against 150 N m (ratio 1.1-1.5). h_max is therefore scaled by 5 on every axis:
# [1500, 1500, 1500, 750, 750, 750] (1.28x the peak sway need; the extra moment margin is for the
# Munk moments of the 8.7 m start at up to 2.7 m/s: with 300 N m even the ideal-estimator loop
# tumbles).
# Weights: Q_y = Q_u = I barely moves the vehicle (PAPER_NOTES 12); attitude 1e3x the position.
# Estimator: at the sine's speeds eq 33's coefficient matrix is an unstable Euler model (spectral
# radius 1.72 per step at nu = [1, 2.5, 0.3, 0, 0, 0]) and the literal ESKF diverges even
# observing the loop open-loop: estimator.linearisation = jacobian (EKF form, not in the paper).
# theta0 = 1 and q_k = 1e-4 on the linear current only make the current estimate adapt fast; it
# then absorbs part of the controller's model error (Euler, A frozen over the horizon).
# Result: ~0.7-0.9 m, not cm (docs/tuned.md): the limit is the frozen Euler prediction at 2.7 m/s.
extends: ../sine_random_clean.yaml
name: tuned_sine_random_clean
description: "tuned, sine, random current, without measurement noise"
provenance:
  label: tuned
  changes: >-
    mpc.h_max [300,300,300,150,150,150] -> [1500,1500,1500,750,750,750] (the sine needs up to
    1,169 N and 222 N m of change per step, PAPER_NOTES 20); mpc.Q_y [1,...] ->
    [1e5,1e5,1e5,1e8,1e8,1e8], Q_u I (literal), horizon 10 -> 20; estimator.theta0 1e-6 -> 1,
    q_k 1e-3 -> [1e-4,1e-4,1e-4,0,0,0] (linear current only), Q2 9e-4 -> 1e-5, linearisation
    coefficient -> jacobian (eq 33's coefficient matrix is unstable at the sine's speeds). R0
    and P0 are literal.
mpc:
  h_max: [1500, 1500, 1500, 750, 750, 750]                # paper: [300, 300, 300, 150, 150, 150]
  Q_y: [1.0e+5, 1.0e+5, 1.0e+5, 1.0e+8, 1.0e+8, 1.0e+8]   # paper: I
  Q_u: [1, 1, 1, 1, 1, 1]                                 # paper: I (unchanged)
  horizon: 20                                             # paper: 10
  noise_in_cost: false
estimator:
  theta0: 1.0                                             # paper: 1e-6
  q_k: [1.0e-4, 1.0e-4, 1.0e-4, 0.0, 0.0, 0.0]            # paper: 1e-3 (all six)
  Q2: 1.0e-5                                              # paper: 9e-4
  linearisation: jacobian                                 # paper: coefficient (eq 33)
