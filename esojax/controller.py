"""The ADRC feedback controller (docs/method.md §1.3): cancel the estimated total disturbance.

Order 2: ``u = (-k1 ẑ1 - k2 ẑ2 - ẑ3) / g_hat`` with ``k1 = k²``, ``k2 = 2k``: the compensated
loop ``x1'' ≈ -k2 x1' - k1 x1`` has a double pole at ``-k``. Order 1: ``u = (-k ẑ1 - ẑ2) / g_hat``,
the compensated ``x1' ≈ -k x1`` a pole at ``-k``. The gains are those of ``(s + k)^n``.
"""

__all__ = ["control", "feedback_gains"]

DEFAULT_K = 4.0


def feedback_gains(k, order: int) -> tuple:
    """``k -> (k1, …, kn)``, all n closed-loop poles at ``-k``: ``(k², 2k)`` at order 2, ``(k,)``
    at order 1."""
    return (k * k, 2.0 * k) if order == 2 else (k,)


def control(z: tuple, k, g_hat):
    """The control signal from the observer state ``z = (ẑ1, …, ẑ_{n+1})`` (scalars or matching
    arrays); the order n is ``len(z) - 1``."""
    gains = feedback_gains(k, len(z) - 1)
    u = -gains[0] * z[0]
    for gain, zi in zip(gains[1:], z[1:-1], strict=True):
        u = u - gain * zi
    return (u - z[-1]) / g_hat
