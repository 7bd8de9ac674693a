# esojax demo: the main job on a reference case: tune the ESO from one basic experiment, compare.
# By default the paper's reference M1D system (docs/method.md §4.4) runs its basic experiment; the
# shipped estimator tunes the ESO for J = IAE + IAC; then NN-tuned, ideal, best-bandwidth and the
# basic experiment's bandwidth (ω0 = 25 in the paper's design) are simulated and compared.
defaults:
  - cli_defaults
  - plant: m1d
  - case: ${plant}_reference
  - _self_

weights: {IAE: 1.0, IAC: 1.0, IACD: 0.0, IADEE: 0.0}  # α of J = Σ α·criterion
seed: 0             # noise of the basic and final experiments
estimator: null     # an estimator directory; null: the pretrained one shipped for the plant
checkpoint: null    # the older name of estimator=
plot: demo.png      # the four observers' transients; null: no figure
