"""M1D_LIMITED: the M1D servo of docs/method.md §2.2 on an amplifier that delivers ±1.5 (docs/method.md §2.5).

The same manipulator, parameters, ranges, design and ĝ as ``m1d``; its input saturates at
``|u| ≤ 1.5`` (docs/method.md §1.9), so plant and observer receive the clipped input, and IAC and
IACD are of it. Measured over 1 000 systems drawn from the ranges, the basic experiment's
commanded ``|u|`` peaks above 1.5 in 52 % of them (its median peak is 1.57; 2.6 % of all steps
exceed 1.5): the limit binds in about half the family, mostly in the first second (the
response to x_test0) and under the strongest loads.
"""

import dataclasses

from esojax.plants.base import register
from esojax.plants.m1d import M1D

__all__ = ["M1D_LIMITED", "U_MAX"]

#: The amplifier's range, in the input's units.
U_MAX = 1.5

M1D_LIMITED = register(
    dataclasses.replace(
        M1D,
        name="m1d_limited",
        u_limits=(-U_MAX, U_MAX),
        # M1D's fixed normaliser is the paper's (its IAE/8 assumes the unlimited loop): this family's
        # is fitted on its training split, as any user family's (docs/method.md §6.2).
        criteria_normaliser=None,
    )
)
