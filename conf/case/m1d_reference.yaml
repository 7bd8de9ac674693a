# @package _global_
# docs/method.md §4.4, generalisation: the reference M1D system.
params: {b1: -12.0, b2: -20.0, b3: 0.5, b4: 0.5, b5: 1.0, b6: 0.5, b7: 1.0}
sigma_n: 0.01
x_test0: [-0.5, -0.5]
x0: [0.5, 0.5]
