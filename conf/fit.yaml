# esojax fit: from a plant family to a validated estimator within a wall-time budget
# (esojax.fitting; docs/method.md §6.4). Rerun the same command after an interruption: it continues.
defaults:
  - plant: m1d
  - model: lean
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

out: ???            # the fit's directory: estimator/, report.md and its figures, data/, train/
minutes: 20         # wall-time budget of the whole command, data and report included
seed: 0             # the fit's datasets and initial weights
init: null          # start from another estimator: a directory, or a family whose estimator ships (m1d, ns)
progress: true      # stage lines and bars on stderr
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
