"""Benchmark plants and the protocol for user-defined ones."""

from esojax.plants.base import Plant, get_plant, known_plants, register
from esojax.plants.m1d import M1D, M1DParams
from esojax.plants.motor_speed import MOTOR_SPEED, MotorSpeedParams
from esojax.plants.ns import NS, NSParams

__all__ = [
    "M1D",
    "MOTOR_SPEED",
    "NS",
    "M1DParams",
    "MotorSpeedParams",
    "NSParams",
    "Plant",
    "get_plant",
    "known_plants",
    "register",
]
