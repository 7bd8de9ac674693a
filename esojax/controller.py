"""The ADRC feedback controller (docs/method.md §1.3): cancel the estimated total disturbance.

``u = (-k1 ẑ1 - k2 ẑ2 - ẑ3) / g_hat`` with ``k1 = k²``, ``k2 = 2k``: the
compensated loop ``x1'' ≈ -k2 x1' - k1 x1`` has a double pole at ``-k``.
"""

DEFAULT_K = 4.0


def feedback_gains(k):
    """``k -> (k1, k2) = (k², 2k)``: both closed-loop poles at ``-k``."""
    return k * k, 2.0 * k


def control(z1, z2, z3, k, g_hat):
    """The control signal from the observer state ``(ẑ1, ẑ2, ẑ3)`` (any matching shapes)."""
    k1, k2 = feedback_gains(k)
    return (-k1 * z1 - k2 * z2 - z3) / g_hat
