# @package _global_
# docs/method.md §2.5: the reference M1D system (§4.4) on the ±1.5 amplifier, started far enough
# out that the limit binds: the final experiment's u(0) = 2.0 is clipped to 1.5, as is most of its first 0.6 s.
params: {b1: -12.0, b2: -20.0, b3: 0.5, b4: 0.5, b5: 1.0, b6: 0.5, b7: 1.0}
sigma_n: 0.01
x_test0: [-2.0, 0.0]
x0: [2.5, 0.0]
