# @package _global_
# Several processes (hosts), for esojax train and fit: auto joins under Slurm or Open MPI; true
# always; false never. Without a cluster manager give all three of coordinator (process 0's
# host:port), num_processes and process_id.
distributed: auto   # auto | true | false: join a multi-process run first
coordinator: null   # process 0's host:port (with num_processes and process_id)
num_processes: null # processes in the run
process_id: null    # this process's index, 0 .. num_processes - 1
