gait: {type: fixed, angles: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]}
---set
gait.angles[99999999999]=1
controller.attitude.k1[-1]=2
