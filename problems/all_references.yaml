# One gain set for all three references at once: setpoint (41), line (42) and circle
# (43)-(44), each with the continuous cat trot (T = 2 s) and the modified decoupler, 60 s
# with the error window t >= 20 s. The objective sums the mean integrated squared error of
# the three flights (equal weights) over the nominal plant and 4 plants with 5 % normal
# uncertainty on the plant's mass, inertia, thrust and drag coefficients and arm length (the
# controller keeps its nominal model), each of which must keep every rotor 200 rad/s clear
# of zero, with every closed-loop pole damped at least 0.2, as circle_continuous_gains.yaml.
# Free: the attitude gains (roll and pitch tied) and the position gains (x and y tied), from
# the default gains. After the solve, both points fly 200 held-out plants.
config:
  gait: {type: cat_trot_continuous, amplitude: 0.65, period: 2}
  controller: {decoupler: modified}
  sim: {duration: 60, settle_time: 20, integrator: rk4, step: 0.005}
scenarios:
  - name: setpoint
    set: {reference.type: setpoint}
  - name: line
    set: {reference.type: line}
  - name: circle
    set: {reference.type: circle, initial.position: [5, 0, 0]}
parameters:
  - name: attitude_k1_rp
    paths: ["controller.attitude.k1[0]", "controller.attitude.k1[1]"]
    lower: 10
    upper: 300
    log: true
  - name: attitude_k2_rp
    paths: ["controller.attitude.k2[0]", "controller.attitude.k2[1]"]
    lower: 100
    upper: 20000
    log: true
  - name: attitude_k3_rp
    paths: ["controller.attitude.k3[0]", "controller.attitude.k3[1]"]
    lower: 500
    upper: 200000
    log: true
  - name: position_k1_xy
    paths: ["controller.position.k1[0]", "controller.position.k1[1]"]
    lower: 0.2
    upper: 5
    log: true
  - name: position_k2_xy
    paths: ["controller.position.k2[0]", "controller.position.k2[1]"]
    lower: 0.2
    upper: 5
    log: true
objective:
  - {metric: ise, weight: 1}
constraints:
  invertibility: {enabled: true, margin: 0.1}
  routh: {enabled: true, margin: 0.001}
  run_ok: {enabled: true, min_decoupling_margin: 0.05, rotor_speed_margin: 200}
  poles: {min_damping: 0.2}
uncertainty:
  samples: 4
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
gradient: ad
solver:
  backend: nlopt
  algorithm: slsqp
  ftol_rel: 1e-6
  xtol_rel: 1e-6
  constraint_tol: 1e-5  # as default.yaml: SLSQP ends within a few 1e-6 of its active bounds
  max_evaluations: 400  # SLSQP converges in 15; Ipopt needed 304 (README, shipped problems)
  seed: 1
  multistart: 1
