# The paper's sine (eq 79, section 4.1) with the random current and measurement noise.
# Literal section-4 settings (see paper_base.yaml). The noise enters the MPC cost as in
# eqs 60-72 (mpc.noise_in_cost: true); run with --set mpc.noise_in_cost=false for the honest controller.
extends: paper_base.yaml
description: "paper, sine, random current, with measurement noise F = diag(0.4, 0.3, 0.3, 0.2, 0.4, 0.3)"
trajectory: {kind: sine}
initial: {eta: [5, 5, -45, 0, 0, 0]}
sim: {duration: 100.0}
current: {kind: random, sigma: 0.3, resample: run}
noise: {F: [0.4, 0.3, 0.3, 0.2, 0.4, 0.3]}
mpc: {noise_in_cost: true}
