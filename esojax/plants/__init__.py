"""Benchmark plants and the protocol for user-defined ones."""

from esojax.plants.base import Plant, get_plant, known_plants, register
from esojax.plants.m1d import M1D, M1DParams
from esojax.plants.m1d_limited import M1D_LIMITED
from esojax.plants.motor_speed import MOTOR_SPEED, MotorSpeedParams
from esojax.plants.ns import NS, NSParams
from esojax.plants.universal import UNIVERSAL1, UNIVERSAL2, Universal1Params, Universal2Params

__all__ = [
    "M1D",
    "M1D_LIMITED",
    "MOTOR_SPEED",
    "NS",
    "UNIVERSAL1",
    "UNIVERSAL2",
    "M1DParams",
    "MotorSpeedParams",
    "NSParams",
    "Universal1Params",
    "Universal2Params",
    "Plant",
    "get_plant",
    "known_plants",
    "register",
]
