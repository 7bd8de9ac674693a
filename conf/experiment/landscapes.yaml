# Paper Fig. 13: true vs predicted J = (IAE + IAC)/2 over λ1 and λ2 = λ3, for three setups.
name: landscapes
weights: {IAE: 0.5, IAC: 0.5}
seed: 0
setups:
  - {label: "A: reference M1D", plant: m1d, estimator_plant: m1d,
     params: [-12.0, -20.0, 0.5, 0.5, 1.0, 0.5, 1.0], sigma_n: 0.01, x_test0: [-0.5, -0.5], x0: [0.5, 0.5]}
  - {label: "B: out-of-distribution M1D", plant: m1d, estimator_plant: m1d,
     params: [-30.0, -40.0, 1.0, 1.0, 3.0, 1.0, 3.0], sigma_n: 0.03, x_test0: [0.5, 0.5], x0: [1.0, 1.0]}
  - {label: "C: reference M1D, NS-trained estimator", plant: m1d, estimator_plant: ns,
     params: [-12.0, -20.0, 0.5, 0.5, 1.0, 0.5, 1.0], sigma_n: 0.01, x_test0: [-0.5, -0.5], x0: [0.5, 0.5]}
checkpoints: {m1d: null, ns: null}
