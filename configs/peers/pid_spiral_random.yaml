# PEER (a baseline, not the paper's controller and not the improved one): the improved scenario
# ../improved/spiral_random.yaml (spiral, random current, the paper's measurement noise F = diag(0.4, 0.3, 0.3, 0.2, 0.4, 0.3); estimator mhe, seeds, plant and
# reference unchanged) with controller.kind pid: computed-torque PID on the estimate, gains by pole placement of
# the discretised double integrator (rovtrack/control/pid.py, docs/peers.md), the per-step force change bounded
# by the improved file's h bounds (5x the paper's).
extends: ../improved/spiral_random.yaml
name: pid_spiral_random
description: "peer: pid + mhe, spiral, random current, with measurement noise"
provenance:
  label: peer
  changes: >-
    controller.kind mpc -> pid (computed-torque PID on the mhe estimate, inertial-frame error, inverse-dynamics
    with the estimated current, omega_n 0.5 rad/s, zeta 1, integral pole 0.25 omega_n, tau(k) - tau(k-1) within
    [1500, 1500, 1500, 750, 750, 750]); estimator eskf -> mhe (as ../improved/spiral_random.yaml: window 20).
controller:
  kind: pid
  omega_n: 0.5                                           # [rad/s], omega_n T = 0.25 at T = 0.5 s
  zeta: 1.0                                              # [-], critically damped pair
  integral_ratio: 0.25                                   # [-], integral pole at s = -0.25 omega_n
  h_max: [1500, 1500, 1500, 750, 750, 750]      # [N, N m], as ../improved/spiral_random.yaml
