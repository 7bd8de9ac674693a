"""Paper Fig. 14: one plant's estimator tuning another plant's systems (same machinery as monte_carlo)."""

from esojax.experiments.monte_carlo import run

__all__ = ["run"]
