# Paper Table 3: the NS case of docs/method.md §4.4 under its three weightings; NN vs ideal vs bandwidth.
name: tuning_table
plant: ns
case: {params: [1.0, 0.5, 1.0, 1.0, 0.15, 1.0], sigma_n: 0.007, x_test0: [0.2, 0.1], x0: [-0.9, -0.5]}
weightings:
  - {IAE: 10.0, IAC: 1.0}
  - {IAE: 20.0, IAC: 1.0, IACD: 0.005}
  - {IAE: 50.0, IADEE: 0.1}
paper:  # J and Λ as printed in the paper (NN / ideal / bandwidth)
  - {nn: 7.01, ideal: 6.99, bandwidth: 7.04, nn_lambda: [-17.6, -17.6, -13.5], ideal_lambda: [-25.9, -13.5, -13.5], omega0: -17.6}
  - {nn: 11.46, ideal: 11.46, bandwidth: 11.48, nn_lambda: [-13.5, -13.5, -9.3], ideal_lambda: [-13.5, -13.5, -9.3], omega0: -13.5}
  - {nn: 7.7, ideal: 7.54, bandwidth: 7.54, nn_lambda: [-38.4, -38.4, -34.3], ideal_lambda: [-34.3, -34.3, -34.3], omega0: -34.3}
checkpoint: null   # null: the shipped NS estimator
seed: 0
