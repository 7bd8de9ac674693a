"""esojax: tune the extended state observer of an ADRC loop from one closed-loop experiment."""

import os


def _one_cpu_device_per_core() -> None:
    # XLA runs one CPU device's loop on one core: a device per core lets sharded batches
    # use them all. Only possible before JAX starts its backends, and never against an
    # explicit choice (JAX_NUM_CPU_DEVICES, XLA_FLAGS, or jax.config.update before the import).
    if "JAX_NUM_CPU_DEVICES" in os.environ or "host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return
    import jax

    if jax.config.jax_num_cpu_devices != -1:  # -1: JAX's "not set"
        return

    try:
        jax.config.update("jax_num_cpu_devices", len(os.sched_getaffinity(0)))
    except RuntimeError:  # the caller already ran JAX: keep what it has
        pass


_one_cpu_device_per_core()

from esojax import data  # noqa: E402
from esojax.criteria import CRITERIA, cost  # noqa: E402
from esojax.design import Design  # noqa: E402
from esojax.estimator import Estimator, load_estimator  # noqa: E402
from esojax.fit import fit  # noqa: E402
from esojax.observer import bandwidth, observer_gains  # noqa: E402
from esojax.plants import M1D, MOTOR_SPEED, NS, Plant, get_plant  # noqa: E402
from esojax.simulation import Rollout, simulate  # noqa: E402
from esojax.tuning import TuneResult, ideal_tune, tune  # noqa: E402

__all__ = [
    "CRITERIA", "Design", "Estimator", "M1D", "MOTOR_SPEED", "NS", "Plant", "Rollout", "bandwidth", "cost",
    "get_plant", "TuneResult", "ideal_tune", "load_estimator", "tune",
    "data", "fit", "observer_gains", "simulate",
]
