vehicle: {mass: 0.5}
reference: &r {type: setpoint, setpoint: {position: [1, 2, 3]}}
initial: {position: [0, 0, 0]}
---set
reference.setpoint.position=[4,5,6]
vehicle.mass=0.6
