parameters:
  - path: "controller.attitude.k1[99999999999]"
    lower: 10
    upper: 200
objective:
  - {metric: ise}
