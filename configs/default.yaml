# tiltopt's built-in default config, written out: `tiltopt simulate` with no CONFIG runs
# exactly this (a test keeps the two equal). The paper's setpoint experiment (41) with the
# fixed gait rho = 0.65 and the modified decoupler, Fig. 4 point B1.
# Equation numbers refer to Shen, Ma, Tsuchiya (see README).
vehicle:                        # section 2
  mass: 0.429                   # m [kg]
  arm_length: 0.1785            # L [m]
  gravity: 9.8                  # g [m/s^2]
  thrust_coefficient: 8.048e-06 # K_f [N s^2/rad^2]
  drag_coefficient: 2.423e-07   # K_m [N m s^2/rad^2]
  inertia: [0.00224, 0.00299, 0.0048]  # diag(I_B) [kg m^2]
plant:                          # the simulated vehicle, where it is not the controller's model
  # Each key below set to a value overrides vehicle.* in the dynamics (1)-(6) only; the
  # controller (decoupler, feedback linearization, hover trim) keeps vehicle.*. null = the
  # vehicle's value. With every key at its default, results are exactly the ideal model's.
  mass: null                    # m [kg]
  arm_length: null              # L [m]
  gravity: null                 # g [m/s^2]
  thrust_coefficient: null      # K_f [N s^2/rad^2]
  drag_coefficient: null        # K_m [N m s^2/rad^2]
  inertia: null                 # diag(I_B) about the center of mass [kg m^2]
  center_of_mass: [0, 0, 0]     # offset from the arms' center, body frame [m]
  servo:                        # tilt servos: alpha' = clamp((alpha_cmd - alpha) / tc, +-rate)
    time_constant: 0            # [s]; 0 = ideal servo (alpha = alpha_cmd)
    rate_limit: .inf            # [rad/s]; .inf = none (finite needs time_constant > 0)
  rotor:                        # rotor (ESC) limits
    min_speed: 0                # |varpi_i| at or below this: diverged [rad/s]
    max_speed: .inf             # |varpi_i| clipped here [rad/s]
    max_acceleration: .inf      # |d varpi_i / dt| clipped here [rad/s^2]
gait:                           # section 4 and docs/gaits.md; cat trots: (-rho, -rho, rho, rho)
  type: fixed                   # fixed | cat_trot_instant (33) | cat_trot_continuous (34) | periodic
  rho: 0.65                     # fixed gait tilt [rad]
  angles: null                  # fixed gait: four explicit angles [rad], overrides rho
  # periodic: alpha_i(t) = bias_i + amplitude * amplitudes_i * w(t / period + phases_i)
  waveform: square              # periodic: square | triangle | sine | smooth_square | fourier
  pattern: cat_trot             # periodic: cat_trot | pair_14_23 | pair_13_24 | in_phase | wave
  amplitude: 0.65               # A, cat trots and periodic [rad]
  period: 2                     # T, cat trots and periodic [s]
  switch_fraction: 0.5          # smooth_square: share s in (0, 1] of each half period ramping
  harmonics: [1, 0, 0, 0, 0, 0, 0, 0]  # fourier: (a1, b1, ..., a4, b4) of cos/sin(2 pi k x)
  bias: [0, 0, 0, 0]            # periodic: bias_i [rad]
  amplitudes: null              # periodic: amplitude_i / A; null = the pattern's signs
  phases: null                  # periodic: phase_i [periods]; null = the pattern's
controller:
  decoupler: modified           # conventional (7)-(8) | modified (9)-(11) | exact (docs/exact_decoupler.md)
  yaw_reference: 0              # psi_r [rad]
  attitude:                     # (26): diagonals of K_P1, K_P2, K_P3 (roll, pitch, yaw)
    k1: [60, 60, 60]            # on the second-derivative error; (s + 20)^3 per axis
    k2: [1200, 1200, 1200]      # on the first-derivative error
    k3: [8000, 8000, 8000]      # on the angle error
  altitude:                     # (27): K_PZ1, K_PZ2, K_PZ3 as printed
    k1: 10
    k2: 5
    k3: 10
  position:                     # (28) as printed
    k1: [1, 1]                  # (K_X1, K_Y1), velocity error
    k2: [1, 1]                  # (K_X2, K_Y2), position error
reference:
  type: setpoint                # setpoint (41) | line (42) | circle (43)-(44)
  acceleration_feedforward: false  # section 6.3 feeds no acceleration forward
  setpoint:
    position: [0, 0, 0]         # [m]
  line:
    start: [0, 0, 0]            # [m] at t = 0
    velocity: [1.5, 1.5, 0]     # [m/s]
  circle:
    center: [0, 0, 0]           # [m]
    radius: 5                   # [m]
    angular_rate: 0.1           # [rad/s]
initial:                        # section 6.4: at rest, level, |varpi_i| = 300 rad/s
  position: [0, 0, 0]           # [m]
  velocity: [0, 0, 0]           # [m/s]
  attitude: [0, 0, 0]           # roll, pitch, yaw [rad]
  body_rates: [0, 0, 0]         # omega_B [rad/s]
  rotor_speed: [-300, 300, -300, 300]  # signed varpi_i [rad/s]
sim:
  duration: 100                 # [s]
  settle_time: 50               # sup_error, ise, iae, effort over t >= this [s]
  integrator: dop853            # dop853 (adaptive 8(5,3), dense output) | dopri5 (adaptive
                                # 5(4), dense output) | rk4 (fixed step); the defaults keep
                                # every paper config within 2e-8 m of RK4 at h = 0.2 ms
                                # (README, Integration and accuracy)
  step: 0.005                   # rk4 step; dop853, dopri5 first trial step [s]
  rtol: 1e-06                   # dop853, dopri5 only
  atol: 1e-06                   # dop853, dopri5 only
  max_step: 0.2                 # dop853, dopri5 only [s]
  max_attitude: 1.2             # |roll| or |pitch| beyond this: diverged [rad]; < pi/2
  max_position_error: 1000      # beyond this: diverged [m]
  min_decoupling_margin: 0.001  # normalized |det Delta| below this: singular
  max_steps: 10000000           # most integrator steps (accepted + rejected) of one run;
                                # settings that need more (sim.step, sim.max_step,
                                # gait.period, output.interval against sim.duration) are
                                # rejected, a run that reaches it ends with status step_limit
output:
  trajectory: true              # write trajectory.csv
  interval: 0.01                # time between rows [s]; 0 = every step
  plot: true                    # write plot.png (gnuplot)
  max_rows: 1000000             # most trajectory rows of one flight (about 360 MB of csv);
                                # a flight that reaches it writes only its last row after
                                # (summary.json: trajectory_truncated, and a warning)
