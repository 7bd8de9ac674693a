"""Joining a multi-process JAX run (several hosts, or several processes on one) before training.

Under Slurm (``srun``, ``SLURM_NTASKS > 1``) or Open MPI (``mpirun``, ``OMPI_COMM_WORLD_SIZE >
1``) ``jax.distributed.initialize()`` finds the coordinator, the process count and this
process's rank by itself; elsewhere they are given explicitly (the coordinator's
``host:port``, the number of processes, this one's index). After it, ``jax.devices()`` lists
every process's devices and training runs data parallel over all of them
(:mod:`esojax.parallel`).
"""

from __future__ import annotations

import os

import jax
import numpy as np
from jax.experimental import multihost_utils

__all__ = ["initialize"]

#: ``distributed=`` choices: ``auto`` joins a run only under a cluster manager that started
#: several processes; ``true`` always (the cluster manager or the explicit arguments say how).
MODES = ("auto", "true", "false")


def launched_by_cluster_manager() -> bool:
    """Several processes were started by Slurm or Open MPI."""
    for name in ("SLURM_NTASKS", "OMPI_COMM_WORLD_SIZE"):
        try:
            if int(os.environ.get(name, "1")) > 1:
                return True
        except ValueError:
            pass
    return False


def initialize(
    mode: str | bool = "auto",
    *,
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
) -> bool:
    """Call ``jax.distributed.initialize`` when ``mode`` asks for it; return whether this
    process is part of a multi-process run.

    Must run before anything starts a JAX backend (``esojax train`` and ``esojax fit`` call it
    first). Calling it again in an initialised process does nothing.

    Raises:
      ValueError: an unknown mode, or explicit arguments given only in part.
    """
    mode = str(mode).lower()
    if mode not in MODES:
        raise ValueError(f"distributed must be one of {list(MODES)}, got {mode!r}")
    explicit = (coordinator, num_processes, process_id)
    if any(x is not None for x in explicit) and not all(x is not None for x in explicit):
        raise ValueError("coordinator, num_processes and process_id go together: give all three or none")
    wanted = mode == "true" or (mode == "auto" and (launched_by_cluster_manager() or coordinator is not None))
    if not wanted:
        return False
    if not jax.distributed.is_initialized():
        if coordinator is None:
            jax.distributed.initialize()
        else:
            jax.distributed.initialize(
                coordinator_address=coordinator, num_processes=int(num_processes), process_id=int(process_id)
            )
    return jax.process_count() > 1


def from_process_0(value):
    """Process 0's ``value`` (a bool or a number) on every process of a multi-process run, as
    the same type; ``value`` itself in a single process. Every process must call it: it is a
    collective, so it also waits for process 0 to get there."""
    if jax.process_count() == 1:
        return value
    return type(value)(multihost_utils.broadcast_one_to_all(np.asarray(value)))
