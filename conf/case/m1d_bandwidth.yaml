# @package _global_
# docs/method.md §4.4, the criteria-vs-ω0 figure (paper Fig. 2). The paper gives no x_test0 here.
params: {b1: -8.8255, b2: -20.169, b3: 0.25, b4: 0.25, b5: 2.0, b6: 1.0, b7: 1.0}
sigma_n: 0.0059
x_test0: [1.0, 0.0]
x0: [1.0, 0.0]
