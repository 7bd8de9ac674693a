# Beyond the paper: training recipes compared on one budget, by validation MAPE (issue #5).
name: estimator_recipes
plant: m1d
data_root: data      # data/<plant>; missing train/validation splits are generated (about 1.5 min)
runs_root: runs/estimator_recipes   # resumable checkpoints of each recipe (not committed)
train_samples: 20000                # the first samples of the train split
validation_samples: 4000
epochs: 3
seed: 0
recipes:
  paper: {model: paper, lr: 1.0e-4, schedule: constant, loss: mse}
  paper_log_mse: {model: paper, lr: 1.0e-3, schedule: cosine, loss: log_mse}
  lean_mse: {model: lean, lr: 1.0e-3, schedule: cosine, loss: mse}
  lean_log_mse: {model: lean, lr: 1.0e-3, schedule: cosine, loss: log_mse}
shipped: true        # also the shipped estimator's MAPE on the whole validation split
