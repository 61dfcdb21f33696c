vehicle:
  mass: 0.4
  mass: 0.5
---set
vehicle.mass=3
