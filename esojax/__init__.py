"""esojax: tune the extended state observer of an ADRC loop from one closed-loop experiment."""

from esojax.criteria import CRITERIA, cost
from esojax.observer import bandwidth, observer_gains
from esojax.plants import M1D, NS, Plant, get_plant
from esojax.simulation import Rollout, simulate

__all__ = [
    "CRITERIA", "M1D", "NS", "Plant", "Rollout", "bandwidth", "cost", "get_plant",
    "observer_gains", "simulate",
]
