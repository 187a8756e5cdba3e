# IMPROVED AND CHANGED PLANT (not the paper's scenario): the noisy sine with the constant current made trackable by
# ONE physical change: the restoring moments of eq 17 with Table 1's own centre of buoyancy z_b = -0.39 m
# (plant.restoring: true; the paper's eq 17 sets R = 0). Everything else is sine_constant.yaml: the literal noisy
# scenario (F = diag(0.4, 0.3, 0.3, 0.2, 0.4, 0.3), 2 Hz, the paper's reference and start) tracked by ltv_mpc + mhe
# with bounds 5x the paper's. Why: with R = 0 the Munk moment of the 2.5 m/s sway makes a roll-heave mode grow at
# 0.93 1/s (1.59x per 0.5 s step) at the sway-speed peaks; the best filter of the 0.2 rad roll measurements
# (exact model, known start, no process noise) is still 0.10 rad off there, and the ltv_mpc loop (ekf or mhe) rolls over
# (19 of 20 seeds). Table 1's z_b turns that mode into a 0.12 1/s one (1.06x per step) and the filter's roll error
# falls to ~0 (python -m rovtrack.study.sine_mode, docs/improved.md "Noisy scenarios").
# Smallest change: one parameter the paper itself gives (Table 1), no change of the sensor, the rate or the
# controller; a faster rate (0.25 s) or 10x less roll/pitch noise does not suffice (docs/improved.md).
# Seeds 100-119 with mhe (tools/mhe_runs.py): none / constant current: met (mean 0.092 / 0.103 m, no tumble; with ekf
# 0.114 / 0.185 m); random: 0.102 m over 19 seeds, one seed (118, a 1.1 m/s current across the sine) rolls over at
# 63 s, where the relative sway of 3.6 m/s outruns the restoring moment (with ekf too); sine_random_trackable.yaml
# therefore adds a second change (roll and pitch noise / 10) and loses none (docs/improved.md).
# The components' models follow plant.restoring (Setup.vehicle; tests/test_sine_mode.py).
extends: sine_constant.yaml
name: improved_sine_constant_trackable
description: "improved (ltv_mpc + mhe), sine, constant current, measurement noise, restoring moments on (Table 1 z_b)"
provenance:
  label: improved
  changes: >-
    As sine_constant.yaml (ltv_mpc + mhe, bounds 5x the paper's), and plant.restoring false -> true: the restoring
    moments of eq 17 with Table 1's z_b = -0.39 m (x_b = y_b = 0, W = B), which eq 17 drops (R = 0). Why: with
    R = 0 the sway's Munk moment makes an unstable roll-heave mode (0.93 1/s at the sway-speed peaks) that no
    filter of the paper's 0.2 rad roll noise observes well enough (best filter 0.10 rad off); with z_b the mode
    grows at 0.12 1/s and the noisy sine is tracked (docs/improved.md, "Noisy scenarios").
plant:
  restoring: true                                         # eq 17 with Table 1's z_b = -0.39 m (paper: R = 0)
