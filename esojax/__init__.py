"""esojax: tune the extended state observer of an ADRC loop from one closed-loop experiment.

``import esojax`` is cheap: the public names below load their modules (and JAX) when first
used (PEP 562), so the console script's ``--help`` and ``--version`` answer without JAX.
"""

import importlib
import importlib.util
import os
import sys


def _one_cpu_device_per_core() -> None:
    # XLA runs one CPU device's loop on one core: a device per core lets sharded batches
    # use them all. Only possible before JAX starts its backends, and never against an
    # explicit choice (JAX_NUM_CPU_DEVICES, XLA_FLAGS, or jax.config.update before the import).
    flags = os.environ.get("XLA_FLAGS", "")
    if "JAX_NUM_CPU_DEVICES" in os.environ or "host_platform_device_count" in flags:
        return
    cores = len(os.sched_getaffinity(0))
    jax = sys.modules.get("jax")
    if jax is None:
        # XLA reads this flag when JAX starts its CPU backend, so this import need not load JAX.
        # Processes started from this one inherit it as they would an exported XLA_FLAGS, and
        # their own XLA_FLAGS or JAX_NUM_CPU_DEVICES still decides.
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={cores}".strip()
        return
    if jax.config.jax_num_cpu_devices != -1:  # -1: JAX's "not set"
        return
    try:
        jax.config.update("jax_num_cpu_devices", cores)
    except RuntimeError:  # the caller already ran JAX: keep what it has
        pass


_one_cpu_device_per_core()

#: public name -> the module that defines it (``data``: the module itself).
_PUBLIC = {
    "CRITERIA": "esojax.criteria",
    "cost": "esojax.criteria",
    "Design": "esojax.design",
    "default_lambdas": "esojax.defaults",
    "Estimator": "esojax.estimator",
    "load_estimator": "esojax.estimator",
    "fit": "esojax.fitting",
    "bandwidth": "esojax.observer",
    "observer_gains": "esojax.observer",
    "M1D": "esojax.plants",
    "M1D_LIMITED": "esojax.plants",
    "MOTOR_SPEED": "esojax.plants",
    "NS": "esojax.plants",
    "Plant": "esojax.plants",
    "get_plant": "esojax.plants",
    "Rollout": "esojax.simulation",
    "simulate": "esojax.simulation",
    "TuneResult": "esojax.tuning",
    "ideal_tune": "esojax.tuning",
    "tune": "esojax.tuning",
    "tune_in_units": "esojax.tuning",
    "tune_universal": "esojax.tuning",
    "LoopUnits": "esojax.units",
    "EsojaxWarning": "esojax.warning_categories",
    "TrustUnavailable": "esojax.warning_categories",
    "UnfamiliarRecording": "esojax.warning_categories",
    "data": "esojax.data",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name not in _PUBLIC:
        # A submodule (esojax.simulation, esojax.tuning, ...), as an eager package would have it.
        if importlib.util.find_spec(f"{__name__}.{name}") is None:
            raise AttributeError(f"module 'esojax' has no attribute {name!r}")
        return importlib.import_module(f"{__name__}.{name}")
    module = importlib.import_module(_PUBLIC[name])
    value = module if module.__name__ == f"esojax.{name}" else getattr(module, name)
    globals()[name] = value  # loaded once
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
