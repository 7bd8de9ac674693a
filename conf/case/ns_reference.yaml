# @package _global_
# docs/method.md §4.4, the NS tuning table (paper Table 3).
params: {a1: 1.0, a2: 0.5, a3: 1.0, a4: 1.0, a5: 0.15, a6: 1.0}
sigma_n: 0.007
x_test0: [0.2, 0.1]
x0: [-0.9, -0.5]
