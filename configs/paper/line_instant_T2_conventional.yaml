# Line reference, gait cat_trot_instant (T = 2 s), conventional decoupler.
# Paper: Shen, Ma, Tsuchiya, "Feedback Linearization Based Tracking Control of A Tilt-rotor
# with Cat-trot Gait Plan". Section 6.2, Fig. 6.
# Gains: the stable default set (attitude triple pole at -20: k1 = 60, k2 = 1200,
# k3 = 8000 per axis; altitude (10, 5, 10) and position (1, 1) as printed), i.e. the
# built-in defaults, so they are not repeated here. See configs/paper/README.md.
gait:
  type: cat_trot_instant
  amplitude: 0.65
  period: 2
controller:
  decoupler: conventional
reference:
  type: line
  line:
    start: [0, 0, 0]
    velocity: [1.5, 1.5, 0]
initial:
  position: [0, 0, 0]
sim:
  duration: 100
  settle_time: 50
