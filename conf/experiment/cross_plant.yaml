# Paper Fig. 14: the M1D-trained estimator tunes 100 random NS systems, vs a random ω0.
name: cross_plant
systems: 100
setups:
  - {plant: ns, estimator_plant: m1d, weights: {IAE: 0.989, IAC: 0.01, IACD: 0.001}, label: "NS tuned by the M1D estimator, J = 0.989 IAE + 0.01 IAC + 0.001 IACD (Fig. 14)"}
checkpoints: {m1d: null, ns: null}
seed: 1
