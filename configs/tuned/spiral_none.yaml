# TUNED (not the paper's settings): the paper's spiral (eq 80) with no current and the measurement
# noise F = diag(0.4, 0.3, 0.3, 0.2, 0.4, 0.3). Honest controller: mpc.noise_in_cost = false
# (the paper's cost uses the realised noise n(k), an oracle: PAPER_NOTES 11).
# Extends the literal scenario ../spiral_none.yaml. Bounds and plant stay literal.
# Why: R0 = 9e-4 against noise std 0.2-0.4 and a current random walk of 2.4e4 per step make the
# literal filter diverge (estimate 1 km off by t = 5.5 s; PAPER_NOTES 8). Here R0 = F^2 (the true noise), theta0 =
# 1e-3 (a plain Kalman predictor), only the three linear current components are estimated (the
# angular current is zero by construction, eq 16: q_k[3:] = 0 and P0's angular entries are 0),
# with a random walk of 1001 * 24 * 4e-10 = 9.6e-6 (m/s)^2 per step. The ESKF propagates with
# the Jacobian of eq 21 (estimator.linearisation: jacobian, not in the paper), as in the
# constant-current file, where eq 33's coefficient matrix diverges on 2 of 3 seeds (here it
# does not: docs/tuned.md). The controller is gentler on position (Q_u = 10 on
# forces) and strong on attitude (the 0.2-0.4 rad attitude noise is the limiting factor).
# Measured numbers: docs/tuned.md.
extends: ../spiral_none.yaml
name: tuned_spiral_none
description: "tuned, spiral, none current, with measurement noise"
provenance:
  label: tuned
  changes: >-
    mpc.noise_in_cost true -> false (honest, PAPER_NOTES 11); mpc.Q_y [1,...] ->
    [1e5,1e5,1e5,1e8,1e8,1e8], Q_u [1,...] -> [10,10,10,0.1,0.1,0.1], horizon 10 -> 20;
    estimator.R0 9e-4 -> F^2 = [0.16,0.09,0.09,0.04,0.16,0.09] (the true noise), theta0 1e-6 ->
    1e-3, q_k 1e-3 -> [4e-10,4e-10,4e-10,0,0,0] (linear current only, random walk 9.6e-6 instead
    of 2.4e4 per step, PAPER_NOTES 8), Q2 9e-4 -> 1e-6, linearisation coefficient -> jacobian
    (EKF form, as for the constant current, where eq 33's coefficient matrix diverges on 2 of
    3 seeds). Bounds and P0 are literal.
mpc:
  Q_y: [1.0e+5, 1.0e+5, 1.0e+5, 1.0e+8, 1.0e+8, 1.0e+8]   # paper: I
  Q_u: [10, 10, 10, 0.1, 0.1, 0.1]                        # paper: I
  horizon: 20                                             # paper: 10
  noise_in_cost: false                                    # paper scenario: true (oracle)
estimator:
  R0: [0.16, 0.09, 0.09, 0.04, 0.16, 0.09]                # F^2; paper: 9e-4
  theta0: 1.0e-3                                          # paper: 1e-6
  q_k: [4.0e-10, 4.0e-10, 4.0e-10, 0.0, 0.0, 0.0]         # paper: 1e-3 (all six)
  Q2: 1.0e-6                                              # paper: 9e-4
  linearisation: jacobian                                 # paper: coefficient (eq 33)
