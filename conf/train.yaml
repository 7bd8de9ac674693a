# esojax train: fit the performance estimator on a dataset made by esojax generate.
defaults:
  - plant: m1d
  - model: paper
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

data: ???           # dataset directory holding train/ and validation/
validation: null    # another dataset directory to take validation/ from (fine-tuning on a fresh train split)
out: runs/${plant.name}-${model.name}   # checkpoints, metrics.jsonl, estimator/
lr: 1e-4            # Adam's learning rate (the top of the schedule)
batch_size: 128     # samples a step (groups on a grouped split)
epochs: 100         # passes over the train split; the best validation loss is kept
seed: 0             # initial weights and the batch order
loss: mse           # mse | mae on the [0, 1] targets; log_mse on log criteria (relative)
rank_weight: 0.0    # grouped data (generate group=K): weight of the within-group log-error term
schedule: constant  # constant | cosine
init: null          # fine-tune: an estimator directory, or pretrained (the shipped one)
max_train: null     # first samples only (quick runs)
max_validation: null  # first validation samples only (quick runs)
progress: true      # a bar per epoch (the epoch summaries print either way)
devices: auto      # split steps over: auto (all; one per process on CPUs) | all
# Several processes (hosts): auto joins under Slurm or Open MPI; true always; false never.
# Without a cluster manager give all three of coordinator (process 0's host:port),
# num_processes and process_id.
distributed: auto   # auto | true | false: join a multi-process run first
coordinator: null   # process 0's host:port (with num_processes and process_id)
num_processes: null # processes in the run
process_id: null    # this process's index, 0 .. num_processes - 1

hydra:
  output_subdir: null
  run: {dir: .}
  job: {chdir: false}
