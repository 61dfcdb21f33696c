# The default problem of `tiltopt optimize` (run without PROBLEM): the attitude gains of the
# third-order PD (26), roll and pitch tied (yaw keeps its default), for the line reference
# with the continuous cat trot (T = 2 s) and the modified decoupler, minimizing the mean
# integrated squared position error over t in [10, 30] s on the nominal plant and 16
# plants with 5 % normal uncertainty on the plant's mass, inertia, thrust and drag
# coefficients and arm length (the controller keeps its nominal model: a real mismatch),
# each of which must keep every rotor 150 rad/s clear of zero, with every closed-loop pole
# damped at least 0.2 (without it the optima are attitude loops damped 0.1 that lose
# held-out plants) and no rotor asked for more than 5e4 rad/s^2 (without it Ipopt's optimum
# asks 2.1e5 in a start-up transient the 5 ms step does not resolve, and crashes under
# dopri5). It starts from the default gains (a triple attitude pole at -20); SLSQP with AD
# gradients. After the solve, both points fly 200 held-out plants and the integration
# check. See problems/README.md.
config:
  gait: {type: cat_trot_continuous, amplitude: 0.65, period: 2}
  controller: {decoupler: modified}
  reference: {type: line}
  sim: {duration: 30, settle_time: 10, integrator: rk4, step: 0.005}
scenarios:
  - name: line
parameters:
  # In a flow list, paths with an index must be quoted ([ ] are YAML's list brackets).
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
objective:
  - {metric: ise, weight: 1}
constraints:
  invertibility: {enabled: true, margin: 0.1}
  routh: {enabled: true, margin: 0.001}
  run_ok: {enabled: true, min_decoupling_margin: 0.05, rotor_speed_margin: 150}
  # Damping ratio of every axis' closed-loop poles; 0.2 is what the fixed axes allow (the
  # default altitude loop's pair is damped 0.202).
  poles: {min_damping: 0.2}
  # rad/s^2, on every plant: the default gains ask at most 1.7e4, SLSQP's optimum 1.4e4.
  metric_bounds: [{metric: max_rotor_acceleration, upper: 50000}]
uncertainty:
  samples: 16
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
  constraint_tol: 1e-5  # SLSQP ends within 3e-6 of the damping bound (dimensionless)
  max_evaluations: 100
  seed: 1
  multistart: 1
