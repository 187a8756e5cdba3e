# IMPROVED (not the paper's controller): the paper's spiral with the random current and the paper's measurement noise
# F = diag(0.4, 0.3, 0.3, 0.2, 0.4, 0.3), tracked by controller.kind ltv_mpc (rovtrack/control/ltv/, docs/improved.md)
# from the mhe estimator (moving-horizon estimation on the plant's exact step, docs/mhe.md). Extends the literal noisy scenario ../spiral_random.yaml: plant, vehicle, current,
# noise, reference and initial state are literal. Honest: no oracle, the realised noise is not in the cost
# (mpc.noise_in_cost is the paper MPC's and unused by ltv_mpc).
# Changes from the clean files' controller, tuned on seeds 0-19 of the random-current spiral (docs/improved.md):
# the paper's bounds let a seed with a 0.67 m/s current lose the attitude (pitch error 1.4 rad); 5x bounds and
# a 10x heavier angular-rate weight damp the attitude, which the EKF sees only through 0.2-0.4 rad noisy angles.
# Estimator ekf -> mhe (issue 8): the EKF's own position error was 0.10-0.14 m against a known-start causal Cramer-Rao
# bound of 0.067-0.071 m; the MHE (window 10 steps, 1 Gauss-Newton iteration, known start P0 1e-6, q_nu 1e-9,
# current_q 1e-10, tuned on seeds 0-19 by replaying logged runs) is at 1.07-1.11x the bound (docs/mhe.md).
# Large horizontal currents (issue 8 follow-up, docs/improved.md "Large horizontal currents"): a horizontal relative
# flow of ~1 m/s makes the Munk roll/pitch mode of the literal plant (R = 0) unstable at 0.3-0.4 1/s (a vertical
# flow does not), and the attitude then stays 0.07-0.09 rad uncertain even for the best filter. With window 10 seed
# 519 tracked to 0.19 m and tuning seed 44 lost the attitude; window 20 (10 s, about 3 time constants of that
# mode: the estimator is then at 1.05-1.2x its causal bound there), a 10x heavier position weight (1e7: hold the
# estimate on the reference against the larger estimate corrections) and a 10x heavier angular-rate weight (1e7: the
# same positions, smaller attitude excursions) hold seed 44 (0.155 m, att_err_max 0.57 rad). Not tuned on: seeds
# 100-119 0.083 m mean, worst 0.125 m; 3000-3019 0.078 m, worst 0.114 m; 500-519 0.078 m, worst 0.164 m (519, was
# 0.19 m); none diverged or lost the attitude.
# Tuned on seeds 26, 44, 98, 2163 (horizontal currents 0.84-1.04 m/s) and checked on 8 more of seeds 0-99 and
# 2000-2199; the no- and constant-current files keep window 10 and 1e6 (no unstable mode; neutral there).
extends: ../spiral_random.yaml
name: improved_spiral_random
description: "improved (ltv_mpc + mhe), spiral, random current, with measurement noise"
provenance:
  label: improved
  changes: >-
    controller.kind mpc -> ltv_mpc (exact RK4 prediction, RTI linearisation, pose and velocity cost, Riccati
    terminal cost, feed-forward), h_max [300,300,300,150,150,150] -> [1500,1500,1500,750,750,750] (5x the
    paper's), position weight 1e7 (the other files 1e6), roll and pitch weight 1e6 (clean files 1e7), angular-rate
    weight 1e7 (the other noisy files 1e6, clean files 1e5), no attitude_limit (clean files 0.3 rad); estimator eskf -> mhe (moving-horizon
    estimation on the plant's exact step, window 20 (its default 10), 1 Gauss-Newton iteration, known start P0 1e-6,
    R = diag(F^2) from noise.F; docs/mhe.md); mpc.noise_in_cost (the paper MPC's oracle term) unused.
controller:
  kind: ltv_mpc
  horizon: 10                                            # [steps], 5 s
  Q_pose: [1.0e+7, 1.0e+7, 1.0e+7, 1.0e+6, 1.0e+6, 1.0e+7]  # [1/m^2, 1/rad^2]; position 1e7 (other noisy files 1e6); clean files: 1e7 on roll and pitch
  Q_vel: [1.0e+4, 1.0e+4, 1.0e+4, 1.0e+7, 1.0e+7, 1.0e+7]   # [1/(m/s)^2, 1/(rad/s)^2]; rates 1e7 (other noisy files 1e6, clean 1e5)
  R_h: [1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2]     # [1/N^2, 1/(N m)^2], on h - (tau_ff increment)
  terminal: riccati
  terminal_R_scale: 100                                  # the DARE's input weight: 100 R_h = 1
  h_max: [1500, 1500, 1500, 750, 750, 750]               # 5x the paper's [300, 300, 300, 150, 150, 150]
  attitude_limit: null                                   # clean files: 0.3 rad
estimator:
  kind: mhe                                               # on the plant's exact step (docs/mhe.md); otherwise its defaults
  window: 20                                              # [control steps] = 10 s (default 10): large horizontal currents
