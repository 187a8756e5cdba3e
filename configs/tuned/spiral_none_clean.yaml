# TUNED (not the paper's settings): the paper's spiral (eq 80) with no current, no measurement noise.
# Extends the literal scenario ../spiral_none_clean.yaml and changes only the weights, the horizon and the
# ESKF noise model; bounds, plant, estimator form (eq 33 coefficient matrix) stay literal.
# Why: Q_y = Q_u = I makes 1 m cost like 1 N (PAPER_NOTES 12): the literal loop barely moves.
# The attitude needs a stronger weight than the position (the Munk moments with the current beat
# the 150 N m/step bound otherwise), moment increments are made cheap, and N = 20 damps the
# transient that N = 10 overshoots. theta0 = 1 with q_k = 1e-6 gives a current random walk of
# 2 * 24 * 1e-6 = 4.8e-5 (m/s)^2 per step instead of the literal 2.4e4 (PAPER_NOTES 8).
# Measured numbers: docs/tuned.md.
extends: ../spiral_none_clean.yaml
name: tuned_spiral_none_clean
description: "tuned, spiral, none current, without measurement noise"
provenance:
  label: tuned
  changes: >-
    mpc.Q_y [1,...] -> [3e5,3e5,3e5,1e8,1e8,1e8] and Q_u [1,...] -> [1,1,1,0.01,0.01,0.01]
    (literal weights barely move the vehicle, PAPER_NOTES 12; attitude must dominate against the
    Munk moments); mpc.horizon 10 -> 20 (damps the transient); estimator.theta0 1e-6 -> 1, q_k
    1e-3 -> 1e-6, Q2 9e-4 -> 1e-5 (current process variance 4.8e-5 instead of 2.4e4 per step,
    PAPER_NOTES 8). Bounds, R0, P0 and the eq 33 estimator form are literal.
mpc:
  Q_y: [3.0e+5, 3.0e+5, 3.0e+5, 1.0e+8, 1.0e+8, 1.0e+8]   # paper: I
  Q_u: [1, 1, 1, 0.01, 0.01, 0.01]                        # paper: I
  horizon: 20                                             # paper: 10
  noise_in_cost: false
estimator:
  theta0: 1.0                     # paper: 1e-6
  q_k: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6]   # paper: 1e-3
  Q2: 1.0e-5                      # paper: 9e-4
