"""universal2 with two ranges widened (experiments/universal/edges/; not what ships).

The quadratic velocity term q2 from [−2, 2] (universal2: [−1, 1]) and friction smoothed over
ε up to 0.2 (universal2: 0.05), so that NS's `x2²` (q2 = 1) and the friction arm's Coulomb
friction (ε = 0.05) sit inside the family rather than on its edge. It shares universal2's
parameters and design, so universal2's weights fine-tune on it.
"""

import dataclasses
import math

from esojax.plants.universal import UNIVERSAL2

WIDENED = {"q2": (-2.0, 2.0), "le": (math.log(0.003), math.log(0.2))}

UNIVERSAL2_WIDE = dataclasses.replace(
    UNIVERSAL2, name="universal2_wide", param_ranges={**UNIVERSAL2.param_ranges, **WIDENED}
)

#: The same family under universal2's name, to generate data for a fine-tune of the shipped
#: universal2: ``esojax train`` keeps an ``init``'s criteria normaliser only for a family of its
#: name, and the estimator it writes then loads as universal2's.
AS_UNIVERSAL2 = dataclasses.replace(UNIVERSAL2_WIDE, name="universal2")
