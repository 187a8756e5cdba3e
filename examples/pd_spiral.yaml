# The paper's noisy spiral with random current (configs/spiral_random.yaml), controlled by the
# example controller of pd_controller.py instead of the paper's MPC, with the ideal estimator
# (the truth, an oracle) so that only the controller differs. Not the paper's settings.
extends: ../configs/spiral_random.yaml
name: example_pd_spiral
provenance:
  label: custom
mpc: {noise_in_cost: false}
estimator: {kind: ideal}
controller:
  kind: python
  target: "pd_controller.py:ComputedTorquePD"   # relative to this file's folder
  options: {wn: 0.3, zeta: 1.0}
