# The gait's shape (docs/gaits.md): a periodic smooth_square cat trot whose switch fraction
# s, the phase of the second arm pair (rotors 3 and 4, tied), the amplitude A and the period
# T are free, on the line reference with the modified decoupler, minimizing the mean sup
# error after settling (the metric of Figs. 8-9) as its smooth maximum `soft_sup_error` (width
# sim.soft_sup_width = 0.1 mm; within 0.6 mm above it here: at its optimum the largest error
# is reached at two instants that tie, a kink that Ipopt cannot converge at, README) over the
# nominal plant and 8 plants with 5 %
# normal uncertainty on the plant's mass, inertia, thrust and drag coefficients and arm
# length (the controller keeps its nominal model), with the servos' tilt rate 6 A / (s T)
# limited to 1.5 rad/s, as in gait_tilt_rate.yaml (whose continuous cat trot is this
# family's triangle-like end, s = 1, up to the ramp shape; `--set config.gait.waveform=
# triangle` flies it on the same problem). The gains are the defaults. The amplitude is kept
# at 0.3 rad or more: a smaller tilt is a smaller gait, not a better one. After the solve,
# both points fly 200 held-out plants. Measured result: README, "Optimization".
base: ../configs/paper/line_continuous_T2_modified.yaml
config:
  gait: {type: periodic, waveform: smooth_square, pattern: cat_trot}
  sim: {duration: 60, settle_time: 20, integrator: rk4, step: 0.005}  # problems/README.md
scenarios:
  - name: line
parameters:
  - name: switch_fraction
    path: gait.switch_fraction
    lower: 0.05
    upper: 1
    initial: 1
  - name: phase_34
    paths: ["gait.phases[2]", "gait.phases[3]"]
    lower: -0.25
    upper: 0.25
    initial: 0
  - name: amplitude
    path: gait.amplitude
    lower: 0.3
    upper: 0.65
    initial: 0.65
  - name: period
    path: gait.period
    lower: 0.5
    upper: 6
    initial: 3
    log: true
objective:
  - {metric: soft_sup_error, weight: 1}
constraints:
  max_tilt_rate: 1.5
uncertainty:
  samples: 8
  seed: 1
  aggregate: mean
  distributions:
    plant.mass: normal_rel:0.05
    plant.inertia[0]: normal_rel:0.05
    plant.inertia[1]: normal_rel:0.05
    plant.inertia[2]: normal_rel:0.05
    plant.thrust_coefficient: normal_rel:0.05
    plant.drag_coefficient: normal_rel:0.05
    plant.arm_length: normal_rel:0.05
verify: {samples: 200, seed: 2}
solver:
  backend: nlopt
  algorithm: cobyla
  xtol_rel: 1e-5
  max_evaluations: 150
  seed: 1
  multistart: 3
