# Paper Figs. 9-12: 100 random systems per weighting, tuned from one basic experiment each,
# against a random ω0 ~ U[1, 80]; plus the regret against the ideal estimator (not in the paper).
name: monte_carlo
systems: 100
setups:
  - {plant: m1d, weights: {IAE: 1.0}, label: "M1D, J = IAE (Fig. 9)"}
  - {plant: m1d, weights: {IAE: 1.0, IAC: 1.0}, label: "M1D, J = IAE + IAC (Fig. 10)"}
  - {plant: m1d, weights: {IAE: 0.9, IAC: 0.0998, IACD: 0.0002}, label: "M1D, J = 0.9 IAE + 0.0998 IAC + 0.0002 IACD (Fig. 11)"}
  - {plant: ns, weights: {IADEE: 1.0}, label: "NS, J = IADEE (Fig. 12)"}
checkpoints: {m1d: null, ns: null}   # null: the shipped estimators
seed: 0
