# The paper's sine (eq 79, section 4.1) with the constant current, without measurement noise.
# Literal section-4 settings (see paper_base.yaml).
extends: paper_base.yaml
description: "paper, sine, constant current, without measurement noise"
trajectory: {kind: sine}
initial: {eta: [5, 5, -45, 0, 0, 0]}
sim: {duration: 100.0}
current: {kind: constant, velocity: [-0.3, 0.3, 0.3]}
noise: {F: [0, 0, 0, 0, 0, 0]}
