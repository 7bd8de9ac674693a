"""Spreading a batch of independent loops over this process's devices with ``jax.sharding``.

The same code path serves two CPU "devices" (both cores of a laptop, see
``JAX_NUM_CPU_DEVICES``) or several GPUs. Loops never communicate, so several hosts need
no collective runtime: each process (a Slurm task, say) simulates its own part of the
work on its local devices, e.g. its ``shard_range`` of a dataset. The mesh is built from
``jax.local_devices()``, so this holds after ``jax.distributed.initialize()`` as well.
"""

import jax
import numpy as np
from jax.sharding import AxisType, Mesh, NamedSharding, PartitionSpec

BATCH_AXIS = "batch"
#: Loops per device are padded to a multiple of this. XLA's CPU code runs the body of
#: a vectorised loop and its scalar remainder with different instructions (sin, FMA),
#: so without padding a loop's last bits would depend on the batch size around it.
LANES = 64


def batch_mesh() -> jax.sharding.Mesh:
    """A 1-D mesh over this process's devices, named ``"batch"``."""
    # Auto axes: XLA propagates the batch split through vmap'd scans by itself.
    return Mesh(np.array(jax.local_devices()), (BATCH_AXIS,), axis_types=(AxisType.Auto,))


def batch_sharding() -> NamedSharding:
    """Leading axis split over the mesh, everything else replicated."""
    return NamedSharding(batch_mesh(), PartitionSpec(BATCH_AXIS))


def padded_size(n: int) -> int:
    """``n`` rounded up to a whole number of :data:`LANES` on every device."""
    multiple = LANES * jax.local_device_count()
    return -(-n // multiple) * multiple


def pad_batch(tree, size: int):
    """Pad every leaf's leading axis to ``size`` by repeating its last entry.

    Padded loops are real loops (finite inputs) whose results are discarded.
    """

    def pad(x):
        x = np.asarray(x)
        extra = size - x.shape[0]
        if extra == 0:
            return x
        return np.concatenate([x, np.repeat(x[-1:], extra, axis=0)], axis=0)

    return jax.tree.map(pad, tree)


def shard_batch(tree):
    """Place each leaf with its leading axis split over all devices."""
    if jax.local_device_count() == 1:
        return tree
    return jax.device_put(tree, batch_sharding())
