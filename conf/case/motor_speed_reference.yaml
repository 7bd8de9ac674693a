# @package _global_
# docs/method.md §2.4: the reference speed loop, a motor at 5 rad/s with a mid-range load step
# at 2 s and a 2 Hz periodic load; a 4 rad/s set-point step (x0), the basic experiment from 3 rad/s.
params: {c1: 2.0, c2: 8.0, c3: 80.0, c4: 5.0, c5: 25.0, c6: 2.0, c7: 8.0, c8: 2.0}
sigma_n: 0.05
x_test0: [3.0]
x0: [4.0]
