# The paper's spiral (eq 80, section 4.2, Table 2) with the constant current, without measurement noise.
# Literal section-4 settings (see paper_base.yaml).
extends: paper_base.yaml
description: "paper, spiral, constant current, without measurement noise"
trajectory: {kind: spiral}
initial: {eta: [0, 5, 0, 0, 0, 0]}
sim: {duration: 200.0}
current: {kind: constant, velocity: [-0.3, 0.3, 0.3]}
noise: {F: [0, 0, 0, 0, 0, 0]}
