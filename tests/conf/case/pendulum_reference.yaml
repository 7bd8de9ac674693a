# @package _global_
params: {c1: 5.0, c2: 0.3, c3: 5.0, c4: 1.0, c5: 0.5}
sigma_n: 0.005
x_test0: [0.5, 0.0]
x0: [-0.5, 0.2]
