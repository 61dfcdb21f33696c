solver: &c {backend: nlopt, algorithm: cobyla}
parameters:
  - path: controller.attitude.k1[0]
    lower: 10
    upper: 200
objective:
  - {metric: ise}
extra: *c
---set
solver.max_evaluations=2
