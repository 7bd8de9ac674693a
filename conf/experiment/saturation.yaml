# Actuator saturation (docs/method.md §1.9, §2.5; experiments/saturation/README.md): M1D with its
# amplifier limited to |u| <= U, from no limit to strongly binding; the ideal eigenvalues and the
# regret of keeping ω0 = 25 and of the shipped (unlimited) M1D estimator at every level, on the
# same systems; a fitted estimator of m1d_limited at its level (±1.5) when fitted.estimator is set.
name: saturation
plant: m1d
checkpoint: null          # the M1D estimator trained without limits; null: the shipped one
levels: [null, 3.0, 1.5, 1.0, 0.5]
systems: 40
weights:
  - {IAE: 1.0}
  - {IAE: 1.0, IAC: 1.0}
  - {IAE: 0.9, IAC: 0.0998, IACD: 0.0002}
fitted:
  plant: m1d_limited
  estimator: null         # a fit's DIR/estimator, e.g. runs/fit-m1d_limited/estimator
  label: "esojax fit minutes=10"
seed: 3
