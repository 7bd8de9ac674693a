# Train one estimator data parallel over several Slurm nodes (needs `pip install
# hydra-submitit-launcher` and a filesystem shared by the nodes): submitit starts one task per
# node, each task one JAX process; `distributed=auto` sees SLURM_NTASKS > 1 and calls
# jax.distributed.initialize(), which reads the coordinator and ranks from Slurm. Process 0
# writes the metrics, run.json and the export; Orbax saves collectively.
#
#   esojax train -m hydra/launcher=slurm_train hydra.launcher.nodes=4 plant=ns data=/shared/ns \
#       out=/shared/runs/ns model=lean batch_size=128
#
# (-m with no sweep is one job.) `esojax fit -m hydra/launcher=slurm_train ...` takes the same path:
# process 0 plans and makes the data, every node trains.
defaults:
  - submitit_slurm

timeout_min: 240
nodes: 2
tasks_per_node: 1
cpus_per_task: 16
mem_gb: 64
# One CPU device per core of each task (GPUs, where the nodes have them, are found by JAX).
setup:
  - export JAX_NUM_CPU_DEVICES=${hydra.launcher.cpus_per_task}
