# The paper's spiral (eq 80, section 4.2, Table 2) with the none current and measurement noise.
# Literal section-4 settings (see paper_base.yaml). The noise enters the MPC cost as in
# eqs 60-72 (mpc.noise_in_cost: true); run with --set mpc.noise_in_cost=false for the honest controller.
extends: paper_base.yaml
description: "paper, spiral, none current, with measurement noise F = diag(0.4, 0.3, 0.3, 0.2, 0.4, 0.3)"
trajectory: {kind: spiral}
initial: {eta: [0, 5, 0, 0, 0, 0]}
sim: {duration: 200.0}
current: {kind: none}
noise: {F: [0.4, 0.3, 0.3, 0.2, 0.4, 0.3]}
mpc: {noise_in_cost: true}
