# @package _global_
# docs/method.md §4.4, generalisation: an M1D system outside the training ranges.
params: {b1: -30.0, b2: -40.0, b3: 1.0, b4: 1.0, b5: 3.0, b6: 1.0, b7: 3.0}
sigma_n: 0.03
x_test0: [0.5, 0.5]
x0: [1.0, 1.0]
