# Setpoint (41), fixed gait rho = 0.325, modified decoupler.
# Paper: Shen, Ma, Tsuchiya, "Feedback Linearization Based Tracking Control of A Tilt-rotor
# with Cat-trot Gait Plan". Section 6.1, Fig. 4.
# Gains: the stable default set (attitude triple pole at -20: k1 = 60, k2 = 1200,
# k3 = 8000 per axis; altitude (10, 5, 10) and position (1, 1) as printed), i.e. the
# built-in defaults, so they are not repeated here. See configs/paper/README.md.
gait:
  type: fixed
  rho: 0.325
controller:
  decoupler: modified
reference:
  type: setpoint
  setpoint:
    position: [0, 0, 0]
initial:
  position: [0, 0, 0]
sim:
  duration: 100
  settle_time: 50
