# Shared settings of every scenario of the paper (section 4), literal.
# Scenarios extend this file and set the trajectory, the current and the noise.
provenance:
  label: paper
seed: 0
sim:
  dt: 0.5                 # T = 0.5 s
plant:
  integrator: rk4         # truth plant: RK4, 2 sub-steps (the controller's model is Euler, eq 21)
  substeps: 2
  dynamics: paper         # eq 5 as printed (M dnu/dt)
  restoring: false        # eq 17: R = 0
estimator:
  kind: eskf
  R0: 0.0009              # R0 = 0.0009 I_6
  theta0: 1.0e-6
  q_k: 0.001              # q_k,i = 0.001
  Q2: 0.0009              # eq 38
mpc:
  horizon: 10             # N = 10
  Q_y: [1, 1, 1, 1, 1, 1]
  Q_u: [1, 1, 1, 1, 1, 1]
  h_max: [300, 300, 300, 150, 150, 150]
  noise_in_cost: false    # the noisy scenarios turn eqs 60-72's oracle noise term on
metrics:
  t_start: 0.0
