"""The warnings esojax gives, each a category of its own under :class:`EsojaxWarning`.

The library warns wherever the command line prints a warning line, so a Python caller hears
what a CLI user reads, and can filter (``warnings.simplefilter("error", esojax.EsojaxWarning)``)
or catch it (``pytest.warns``).
"""

from __future__ import annotations

__all__ = ["EsojaxWarning", "TrustUnavailable", "UnfamiliarRecording"]


class EsojaxWarning(UserWarning):
    """The base of every warning esojax gives."""


class UnfamiliarRecording(EsojaxWarning):
    """A basic experiment unlike those the estimator was trained on: a novelty above the
    calibration's threshold, or a state or noise level outside the family's training ranges
    (docs/method.md §8.2). The choice and its intervals may not hold for the loop."""


class TrustUnavailable(EsojaxWarning):
    """The estimator carries no calibration: no intervals, no familiarity (docs/method.md §8)."""
