# Gains for the circle reference (initial position (5, 0, 0), on the circle) with the
# continuous cat trot (T = 2 s) and the modified decoupler: the paper's Fig. 12 flight,
# 150 s with the error window t >= 50 s. Free: the attitude gains of (26) (roll and pitch
# tied, yaw fixed) and the position gains of (28) (x and y tied), from the default gains.
# Robust, as default.yaml: the mean ise over the nominal plant and 4 plants with 5 % normal
# uncertainty on the plant's mass, inertia, thrust and drag coefficients and arm length (the
# controller keeps its nominal model), each of which must keep every rotor 200 rad/s clear
# of zero, with the roll and pitch poles damped at least 0.5. Without these the optima lose
# half the held-out plants; with the roll/pitch damping at 0.2 the optimum has a pair damped
# 0.2 at 13 rad/s that the gait's roll/pitch swing excites, and the held-out plants with
# 15-28 % less roll/pitch authority (shorter arm, larger inertia, smaller K_f) than the
# controller's model drive a rotor through zero within 2 s (15 of 200; see
# problems/README.md). After the solve, both points fly 200 held-out plants.
base: ../configs/paper/circle_continuous_T2_modified.yaml
config:
  sim: {integrator: rk4, step: 0.005}  # fixed steps: see problems/README.md
scenarios:
  - name: circle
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
  poles: {min_damping: 0.5, axes: [roll, pitch]}  # the tuned attitude loops; see the header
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
  max_evaluations: 400  # SLSQP converges in 18; Ipopt's slowest end was after 328
  seed: 1
  # Ipopt only (SLSQP ignores these): its acceptable-level stop; see problems/README.md.
  acceptable_tol: 1e-2
  acceptable_iter: 2  # its stationary stretch lasts 3-4 iterations, then it walks off
  acceptable_obj_change_tol: 1e-6
  acceptable_constr_viol_tol: 1e-5
  multistart: 1
