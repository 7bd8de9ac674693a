# Run a multirun sweep of `esojax generate` jobs on Slurm (needs `pip install hydra-submitit-launcher`
# and a filesystem shared by the nodes). Each job writes its own shard range; the split is
# assembled by whichever job finds every shard present (or by one last plain rerun):
#
#   esojax generate -m hydra/launcher=slurm plant=m1d split=train out=/shared/m1d \
#       shard_range=[0,5],[5,10],[10,15],[15,20]
defaults:
  - submitit_slurm

timeout_min: 60
cpus_per_task: 8
tasks_per_node: 1
mem_gb: 16
nodes: 1
# Each job is one JAX process; give it one CPU device per core it is allotted.
setup:
  - export JAX_NUM_CPU_DEVICES=${hydra.launcher.cpus_per_task}
