# esojax evaluate: MAE / MAPE per criterion on the test split, and scatter plots.
defaults:
  - cli_defaults
  - plant: m1d
  - _self_

data: ???           # dataset directory holding test/ (made by esojax generate or fit)
estimator: null     # an estimator directory; null: the pretrained one shipped for the plant
checkpoint: null    # the older name of estimator=
out: evaluation/${plant.name}   # table.md, scatter.png, metrics.json
max_test: null      # first samples of the test split only (quick runs)
