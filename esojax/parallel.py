"""Spreading a batch over devices with ``jax.sharding``: loops over this process's, training over all.

The same code path serves two CPU "devices" (both cores of a laptop, see
``JAX_NUM_CPU_DEVICES``) or several GPUs. Loops never communicate, so several hosts need
no collective runtime to simulate: each process (a Slurm task, say) simulates its own part
of the work on its local devices (:func:`batch_mesh`), e.g. its ``shard_range`` of a dataset.

Training is data parallel over the devices of every process (:func:`data_mesh`, after
``jax.distributed.initialize()``): parameters replicated, each batch split along its leading
axis, each process reading only its own rows (:func:`global_batch`); XLA inserts the
gradient all-reduce. Which devices (:func:`compute_devices`): all of them, except on a CPU,
where one device per process trains faster: XLA already spreads one CPU device's
convolutions and matrix products over every core, and a train step split over the two CPU
devices of a 2-core machine ran at 0.6-0.8x the one-device step (``benchmarks/train.py``). A
forward pass alone (inference) and a loop's scan (one thread per device) do gain from the
split, so predictions and the simulator use every device.
"""

import jax
import numpy as np
from jax.sharding import AxisType, Mesh, NamedSharding, PartitionSpec

__all__ = ["BATCH_AXIS", "compute_devices", "data_mesh", "global_batch", "replicate"]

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


#: ``devices=`` choices for training and inference (see :func:`compute_devices`).
DEVICE_CHOICES = ("auto", "all")


def compute_devices(devices: str = "auto", *, local: bool = False) -> list:
    """The devices a train step or a batch of predictions is split over, in process order.

    ``"all"``: every device (of this process with ``local``). ``"auto"``: the same, but one
    device per process where the devices are CPUs (see the module docstring).
    """
    if devices not in DEVICE_CHOICES:
        raise ValueError(f"devices must be one of {list(DEVICE_CHOICES)}, got {devices!r}")
    found = jax.local_devices() if local else jax.devices()
    if devices == "all" or found[0].platform != "cpu":
        return list(found)
    first = {}
    for device in found:
        first.setdefault(device.process_index, device)
    return [first[p] for p in sorted(first)]


def data_mesh(devices: str = "auto", *, local: bool = False) -> jax.sharding.Mesh:
    """A 1-D ``"batch"`` mesh over :func:`compute_devices`."""
    return Mesh(np.array(compute_devices(devices, local=local)), (BATCH_AXIS,), axis_types=(AxisType.Auto,))


def replicate(tree, mesh: jax.sharding.Mesh):
    """Every leaf as a global array held whole by each device of ``mesh``.

    Each process passes the same values (parameters initialised from the same key, or
    restored from the same checkpoint); built from callbacks so that this holds across hosts.
    """
    sharding = NamedSharding(mesh, PartitionSpec())

    def put(x):
        x = np.asarray(x)
        return jax.make_array_from_callback(x.shape, sharding, lambda index: x[index])

    return jax.tree.map(put, tree)


def global_batch(read, rows: np.ndarray, mesh: jax.sharding.Mesh, size: int | None = None) -> dict:
    """One batch of ``rows`` split over ``mesh``, this process reading only its own rows.

    ``read(rows) -> {name: (len(rows), ...)}`` gathers rows of a split. The batch is padded to
    ``size`` (default ``len(rows)``) rounded up to a whole number of rows per device, by
    repeating the last row; ``"weight"`` ``(N,)`` is 1 for the real rows and 0 for the padding,
    so a weighted mean over it is the mean over ``rows``, whatever the device count.
    """
    n = len(rows)
    size = -(-max(n, size or n) // mesh.size) * mesh.size
    padded = np.concatenate([rows, np.repeat(rows[-1:], size - n)])
    weight = (np.arange(size) < n).astype(np.float32)
    per_process = size // jax.process_count()
    mine = slice(jax.process_index() * per_process, (jax.process_index() + 1) * per_process)
    local = dict(read(padded[mine]), weight=weight[mine])
    sharding = NamedSharding(mesh, PartitionSpec(BATCH_AXIS))
    return {
        name: jax.make_array_from_process_local_data(sharding, np.asarray(x), (size,) + np.shape(x)[1:])
        for name, x in local.items()
    }
