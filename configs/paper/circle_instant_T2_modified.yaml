# Circle reference, gait cat_trot_instant (T = 2 s), modified decoupler.
# Paper: Shen, Ma, Tsuchiya, "Feedback Linearization Based Tracking Control of A Tilt-rotor
# with Cat-trot Gait Plan". Section 6.3, Fig. 11.
# Gains: the stable default set (attitude triple pole at -20: k1 = 60, k2 = 1200,
# k3 = 8000 per axis; altitude (10, 5, 10) and position (1, 1) as printed), i.e. the
# built-in defaults, so they are not repeated here. See configs/paper/README.md.
# The paper does not give the initial position. Starting at the origin (5 m off the
# circle) drives a rotor speed through zero within 0.25 s with the modified decoupler, so
# the run starts on the circle at its t = 0 point, (5, 0, 0), at rest.
gait:
  type: cat_trot_instant
  amplitude: 0.65
  period: 2
controller:
  decoupler: modified
reference:
  type: circle
  acceleration_feedforward: false  # section 6.3: not fed forward
  circle:
    center: [0, 0, 0]
    radius: 5
    angular_rate: 0.1
initial:
  position: [5, 0, 0]
sim:
  duration: 150
  settle_time: 50
