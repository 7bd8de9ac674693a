"""esojax: tune the extended state observer of an ADRC loop from one closed-loop experiment.

``import esojax`` is cheap and changes nothing outside it: the public names below load their
modules (and JAX) when first used (PEP 562), so the console script's ``--help`` and ``--version``
answer without JAX; one CPU device per core is asked for by :func:`use_every_core` (the console
script calls it), not by the import.
"""

import importlib
import importlib.util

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
    "ChoiceRule": "esojax.choice",
    "Recording": "esojax.recording",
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
    "use_every_core": "esojax.cpu_devices",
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
