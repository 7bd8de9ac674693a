"""One XLA CPU device per core, asked for where it is wanted: ``import esojax`` changes nothing.

XLA runs one CPU device's loop on one core, so a batch sharded over the local devices
(:mod:`esojax.parallel`) uses every core only when there is a device per core. That must be
set before JAX starts its CPU backend; :func:`use_every_core` does it, and the console script
calls it. A program of your own calls it first, before any JAX work, or sets
``JAX_NUM_CPU_DEVICES`` / ``XLA_FLAGS=--xla_force_host_platform_device_count=N`` itself.
"""

from __future__ import annotations

import os
import sys

__all__ = ["use_every_core"]


def use_every_core() -> int | None:
    """Ask for one CPU device per core of this process's affinity, unless a choice was made
    already (``JAX_NUM_CPU_DEVICES``, a device count in ``XLA_FLAGS``, or
    ``jax.config.update("jax_num_cpu_devices", n)``) or JAX already started its backends.

    Returns the device count asked for, or ``None`` where the existing choice stands. Without
    JAX imported, the count goes into this process's ``XLA_FLAGS`` (JAX is not imported here),
    which processes started from it inherit as they would an exported one.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if "JAX_NUM_CPU_DEVICES" in os.environ or "host_platform_device_count" in flags:
        return None
    cores = len(os.sched_getaffinity(0))
    jax = sys.modules.get("jax")
    if jax is None:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={cores}".strip()
        return cores
    if jax.config.jax_num_cpu_devices != -1:  # -1: JAX's "not set"
        return None
    try:
        jax.config.update("jax_num_cpu_devices", cores)
    except RuntimeError:  # JAX already runs: keep what it has
        return None
    return cores
