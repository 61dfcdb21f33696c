# The paper's attitude gains as printed in section 3.4: K_P1 = diag(1, 1, 1),
# K_P2 = diag(10, 10, 1), K_P3 = diag(50, 50, 1), on the setpoint with rho = 0.65.
# They violate the paper's own Routh-Hurwitz condition (38) for roll and pitch
# (1 * 10 - 50 < 0) and sit on its boundary for yaw (1 * 1 - 1 = 0):
#   tiltopt check configs/paper/printed_gains.yaml      -> exit 1
#   tiltopt simulate configs/paper/printed_gains.yaml   -> diverged within 0.5 s, exit 1
gait:
  type: fixed
  rho: 0.65
controller:
  decoupler: modified
  attitude:
    k1: [1, 1, 1]
    k2: [10, 10, 1]
    k3: [50, 50, 1]
  altitude:
    k1: 10
    k2: 5
    k3: 10
  position:
    k1: [1, 1]
    k2: [1, 1]
reference:
  type: setpoint
sim:
  duration: 100
  settle_time: 50
