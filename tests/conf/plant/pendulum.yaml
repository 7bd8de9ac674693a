# Example of a user-defined plant: `plant=pendulum` on any command (see tests/plants/pendulum.py).
name: tests.plants.pendulum:PENDULUM
reference:
  params: {c1: 5.0, c2: 0.3, c3: 5.0, c4: 1.0, c5: 0.5}
  x_test0: [0.5, 0.0]
  x0: [-0.5, 0.2]
  sigma_n: 0.005
