# IMPROVED AND CHANGED PLANT AND SENSOR (not the paper's scenario): the noisy sine with the random current made
# trackable by TWO labelled changes, where the none and constant files need one:
# (1) the restoring moments of eq 17 with Table 1's own centre of buoyancy z_b = -0.39 m (plant.restoring: true;
#     the paper's eq 17 sets R = 0), as sine_none/constant_trackable.yaml;
# (2) roll and pitch measurement noise 10x smaller: F = diag(0.4, 0.3, 0.3, 0.02, 0.04, 0.3) (the paper's 0.2 and
#     0.4 rad -> 0.02 and 0.04 rad, 1.1 and 2.3 degrees, an ordinary AHRS's class); positions and yaw keep the
#     paper's noise. The estimator's R follows noise.F (R = diag(F^2)).
# Everything else is sine_random.yaml: the literal noisy scenario (2 Hz, the paper's reference, start and random
# current) tracked by ltv_mpc + mhe with bounds 5x the paper's.
# Why (1): with R = 0 the Munk moment of the 2.5 m/s sway makes a roll-heave mode grow at 0.93 1/s (1.59x per
# 0.5 s step) at the sway-speed peaks and the loop rolls over on 19 of 20 seeds; z_b makes it 0.12 1/s.
# Why (2): a random current of 0.6-1.1 m/s against or across the sine adds to the relative flow and brings the
# mode back with z_b (0.2-0.4 1/s for the whole run with a head current, 0.8-1.2 1/s at the sway peaks with a
# cross current); the best filter's pitch is then 0.06-0.11 rad off and the loop with (1) alone rolled over on
# seeds 118 and 516 (2 of the 100 seeds run) and on 11 of the 20 seeds of 0-1999 with the largest such filter
# error (tools/current_floor.py, docs/improved.md "Large horizontal currents"). With (1) and (2): 0 of those 20
# lost (mean 0.118 m, worst 0.246 m); (2) alone loses all 20; (1) with roll/pitch noise / 5 loses 4 of 20.
# The components' models follow plant.restoring (Setup.vehicle; tests/test_sine_mode.py).
extends: sine_random.yaml
name: improved_sine_random_trackable
description: "improved (ltv_mpc + mhe), sine, random current, restoring moments on (Table 1 z_b), roll/pitch noise / 10"
provenance:
  label: improved
  changes: >-
    As sine_random.yaml (ltv_mpc + mhe, bounds 5x the paper's), and (1) plant.restoring false -> true: the restoring
    moments of eq 17 with Table 1's z_b = -0.39 m (x_b = y_b = 0, W = B), which eq 17 drops (R = 0); (2) noise.F
    roll, pitch 0.2, 0.4 rad -> 0.02, 0.04 rad (the rest of F the paper's). Why: with R = 0 the sway's Munk moment
    makes an unstable roll-heave mode (0.93 1/s at the sway-speed peaks) that no filter of the paper's 0.2 rad roll
    noise observes well enough; z_b makes it 0.12 1/s, but a random current of 0.6-1.1 m/s against or across the
    sine brings it back, and then only a 10x better attitude sensor holds it (docs/improved.md, "Noisy scenarios"
    and "Large horizontal currents").
plant:
  restoring: true                                         # eq 17 with Table 1's z_b = -0.39 m (paper: R = 0)
noise:
  F: [0.4, 0.3, 0.3, 0.02, 0.04, 0.3]                     # [m, m, m, rad, rad, rad]; paper: roll 0.2, pitch 0.4 rad
