# esojax train: fit the performance estimator on a dataset made by esojax generate.
defaults:
  - cli_defaults
  - plant: m1d
  - model: paper
  - _self_
  - distributed     # joining a multi-process run: conf/distributed.yaml
  # Last: merged at the root, a structured config admits no keys after it.
  - train_config    # lr, batch_size, epochs, ...: esojax.train_config.TrainConfig

data: ???           # dataset directory holding train/ and validation/
validation: null    # another dataset directory to take validation/ from (fine-tuning on a fresh train split)
out: runs/${plant.name}-${model.name}   # checkpoints, metrics.jsonl, estimator/; a run there resumes, its settings kept
init: null          # fine-tune: an estimator directory, or pretrained (the shipped one)
progress: true      # a bar per epoch (the epoch summaries print either way)
devices: auto      # split steps over: auto (all; one per process on CPUs) | all
