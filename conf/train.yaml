# esojax train: fit the performance estimator on a dataset made by esojax generate.
defaults:
  - cli_defaults
  - plant: m1d
  - model: lean     # the shipped estimators' model
  - _self_
  - distributed     # joining a multi-process run: conf/distributed.yaml
  # Merged at the root, a structured config admits no new keys after it: only a recipe's fields.
  - train_config    # lr, batch_size, epochs, ...: esojax.train_config.TrainConfig
  - recipe: shipped # shipped (lean, lr 1e-3 cosine, 26 epochs, log_mse) | paper (model=paper lr=1e-4 epochs=100 loss=mse schedule=constant)

data: ???           # dataset directory holding train/ and validation/
validation: null    # another dataset directory to take validation/ from (fine-tuning on a fresh train split)
out: runs/${plant.name}-${model.name}   # checkpoints, metrics.jsonl, estimator/; a run there resumes, its settings kept
init: null          # fine-tune: an estimator directory, or pretrained (the shipped one)
progress: true      # on a terminal only, bars on stderr: "train, epoch 3/26" (the epoch lines print either way)
devices: auto      # split steps over: auto (all; one per process on CPUs) | all
