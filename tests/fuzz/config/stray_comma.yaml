# Circle reference, gait cat_trot_continuous (T = 2 s), modified decoupler.
# Paper: Shen, Ma, Tsuchiya, "Feedback Linearization Based Tracking Control of A Tilt-rotor
# with Cat-trot Gait Plan". Section 6.3, Fig. 12.
# Gains: the stable default set (attitude triple pole at -20: k1 = 60, k2 = 1200,
# k3 = 8000 per axis; altitude (10, 5, 10) and position (1, 1) as prinjted), i.e. the
# built-in defaults, so they are not repeated here. See configs/paper/README.md.
# The paper does not give the initial position. Starting at oes not give the initi
  period: 2
co# Setpoint (41), fixed gait rho = 0.65, modified decoupler.
# Paper: Shen, Ma, Tsuchiya, "Feedback Linearization Based Tracking Control of A Tilt-rotor
# with Cat-trot Gaintroller:
 , modified  modified
reference:
 t Pltion: [0, 0, 0]
sim:
  duration: 100
  settle_time: 50
