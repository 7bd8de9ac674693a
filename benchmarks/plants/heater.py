"""A first-order user plant, written as a user would: the heated block of ``examples/my_heater.py``.

``x1' = -c1 x1 - c2 x1|x1| + c3 u + c4 sin(2π c5 t)``: Newtonian cooling, a radiation-like
quadratic loss, a heater gain the ESO knows to ±60 %, and a periodic heat load. Here on a 2 s
horizon of its own (the fit and CLI tests use it: cheap to simulate).
"""

import dataclasses

from esojax import Design
from examples.my_heater import HEATER as EXAMPLE

HEATER = dataclasses.replace(EXAMPLE, name="heater", design=Design(horizon=2.0))
