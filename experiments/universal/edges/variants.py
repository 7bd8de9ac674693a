"""The benchmark families with one term taken out or scaled (README.md here): which of a family's
terms makes universal2's zero-shot tail.

    PYTHONPATH=.:experiments/universal/edges python benchmarks/universal.py \
        --families variants:NS_Q0 variants:NS_Q05 --out ...
"""

import dataclasses

from benchmarks.plants.friction_arm import FRICTION_ARM
from esojax.plants.ns import NS


def _ns_quadratic(c):
    return lambda p, x1, x2, e: e[0] * x1 + c * x2 * x2


#: NS without its x2² (q2 = 0 in universal2's terms), and with half of it.
NS_Q0 = dataclasses.replace(NS, name="ns_q0", f=_ns_quadratic(0.0))
NS_Q05 = dataclasses.replace(NS, name="ns_q05", f=_ns_quadratic(0.5))
#: NS with a gain that does not vary with x2.
NS_G0 = dataclasses.replace(NS, name="ns_g0", param_ranges={**NS.param_ranges, "a5": (0.0, 0.0)})
#: The friction arm with a gain that does not vary with the angle, and without Coulomb friction.
FA_G0 = dataclasses.replace(
    FRICTION_ARM, name="fa_g0", param_ranges={**FRICTION_ARM.param_ranges, "a5": (0.0, 0.0)}
)
FA_C0 = dataclasses.replace(
    FRICTION_ARM, name="fa_c0", param_ranges={**FRICTION_ARM.param_ranges, "a3": (0.0, 0.0)}
)
