# The gait itself: period T and amplitude A of the continuous cat trot (34) on the line
# reference with the modified decoupler, minimizing the sup error after settling (the
# metric of Figs. 8-9), with the servos' tilt rate 4 A / T limited to 1.5 rad/s. The gains
# are the defaults. The amplitude is kept at 0.3 rad or more: a smaller tilt is a smaller
# gait, not a better one.
base: ../configs/paper/line_continuous_T2_modified.yaml
config:
  sim: {duration: 60, settle_time: 20, integrator: rk4, step: 0.005}
scenarios:
  - name: line
parameters:
  - name: period
    path: gait.period
    lower: 0.5
    upper: 6
    initial: 2
    log: true
  - name: amplitude
    path: gait.amplitude
    lower: 0.3
    upper: 0.65
    initial: 0.65
objective:
  - {metric: sup_error, weight: 1}
constraints:
  max_tilt_rate: 1.5
solver:
  backend: nlopt
  algorithm: cobyla
  xtol_rel: 1e-5
  max_evaluations: 80
  seed: 1
  multistart: 2
