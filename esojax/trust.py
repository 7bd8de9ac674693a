"""How far to trust a tuning (docs/method.md §8): intervals at the choice, and familiarity.

An estimator's :class:`Calibration` is measured once on fresh systems of its family, none of
them seen in training:

- for S *calibration* systems, the estimator's criteria of every grid candidate from the
  system's basic experiment (``predicted (S, M, 4)``) and the truth of every candidate in the
  final experiment, from ``x0`` with a noise realisation of its own
  (``log_ratio = log(true / predicted)``, ``(S, M, 4)``). At tuning time the same choice rule
  (weights, constraints, blur) is replayed on each calibration system, and the log ratios *at
  each system's choice* are the conformity scores of a split-conformal interval: so the
  interval carries the selection effect of the arg-min (the choice lands where the estimator
  underestimates) and the final experiment's own noise, for any weighting;
- for the *familiarity* score, features of the basic experiments of N systems (the encoder's
  embedding, the scaled ẑ's per-channel statistics and the scaled σn and states) give a mean
  and a shrunk covariance that whiten them; a recording's novelty is its mean squared whitened
  distance from the *nearest* of those N recordings, and the threshold is the ``1 - FALSE_ALARM``
  quantile of the scores of N other (held-out) systems.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from esojax.criteria import N_CRITERIA, finite_cost
from esojax.io import atomic_write
from esojax.observer import bandwidth
from esojax.plants import Plant, get_plant
from esojax.recording import Recording
from esojax.simulation import simulate
from esojax.systems import draw_systems

__all__ = [
    "FALSE_ALARM",
    "FILE",
    "LEVEL",
    "MIN_CLASS",
    "SHRINKAGES",
    "Calibration",
    "Familiarity",
    "Trial",
    "basic_experiments",
    "basic_features",
    "basic_recordings",
    "bounded",
    "calibrate",
    "choice_scores",
    "class_scores",
    "conformal_bounds",
    "familiarity",
    "from_arrays",
    "novelty_model",
    "novelty_scores",
    "recording_features",
    "risk_factors",
    "slow_corner",
    "trials",
    "with_familiarity",
]

#: The default coverage of an interval.
LEVEL = 0.9
#: The share of the family's own recordings the familiarity threshold flags.
FALSE_ALARM = 0.02
#: The correlation shrinkages towards the identity the familiarity score chooses from: an
#: embedding of 256 ReLU features has directions with (almost) no spread, which would make any
#: new recording infinitely novel along them, and few recordings need more shrinkage than many.
SHRINKAGES = (0.3, 0.1, 0.03, 0.01, 0.003, 0.001)
#: The least number of calibration choices a class of the intervals (:func:`slow_corner`) is taken
#: alone from; a class with fewer, or too few to bound the interval at its level, takes the
#: pooled scores (docs/method.md §8.1).
MIN_CLASS = 30
#: The file beside ``estimator.json`` that holds a calibration.
FILE = "calibration.npz"


class Familiarity(NamedTuple):
    """The familiarity score of a family (:func:`novelty_model`): ``mean (F,)`` and ``whitening
    (F, F)`` of its :func:`recording_features`, the ``threshold`` above which a recording is
    unfamiliar, the ``held_out (H,)`` scores it is the ``1 - FALSE_ALARM`` quantile of, the
    correlation ``shrinkage`` chosen and the whitened features of the family's recordings,
    ``reference (R, F)`` float16, that a score measures the distance to the nearest of (``None``:
    the distance to the mean, which a calibration without a ``reference`` array scores)."""

    mean: np.ndarray
    whitening: np.ndarray
    threshold: float
    held_out: np.ndarray
    shrinkage: float
    reference: np.ndarray | None = None

    def novelty(self, features) -> np.ndarray:
        """:func:`recording_features` ``(..., F)`` -> novelty scores ``(...)``."""
        return novelty_scores(features, self.mean, self.whitening, self.reference)


@dataclasses.dataclass(frozen=True, eq=False)
class Calibration:
    """What intervals and familiarity need, measured on fresh systems of the family.

    Attributes:
      predicted: ``(S, M, 4)`` float32, the estimator's criteria of the design grid's M candidates
        (``esojax.tuning.candidates``) for each calibration system's basic experiment.
      log_ratio: ``(S, M, 4)`` float16, ``log(true / predicted)``; ``+inf`` where the final
        experiment diverged.
      mean: ``(F,)`` the mean of the familiarity features (:func:`recording_features`);
        whitening: ``(F, F)`` the inverse square root of their standardised, shrunk covariance.
      threshold: novelty above it is unfamiliar; held_out: ``(H,)`` the held-out scores it is
        the ``1 - FALSE_ALARM`` quantile of.
      info: how it was made (family, systems, seed).
      reference: ``(R, F)`` float16, the whitened features of the recordings whose nearest a
        score measures the distance to; ``None`` for a calibration that carries no ``reference``
        array, which scores the distance to the mean (its threshold was set so).
    """

    predicted: np.ndarray
    log_ratio: np.ndarray
    mean: np.ndarray
    whitening: np.ndarray
    threshold: float
    held_out: np.ndarray
    info: dict = dataclasses.field(default_factory=dict)
    reference: np.ndarray | None = None

    def __post_init__(self):
        # The same values laid out criterion by criterion: every tuning's replay of the choice
        # reads them a column at a time (esojax.criteria.finite_cost), 3x faster contiguous.
        # A calibration already laid out so (one rescaled, say) is not copied again.
        columns = np.ascontiguousarray(np.moveaxis(np.asarray(self.predicted), -1, 0))
        object.__setattr__(self, "predicted", np.moveaxis(columns, 0, -1))

    @property
    def systems(self) -> int:
        return len(self.predicted)

    @functools.cached_property
    def columns(self) -> np.ndarray:
        """``(4, S, M)`` float32: :attr:`predicted` criterion by criterion, each contiguous (a view)."""
        return np.ascontiguousarray(np.moveaxis(self.predicted, -1, 0))

    @functools.cached_property
    def finite(self) -> np.ndarray:
        """``(S, M)`` bool: where every predicted criterion is finite, made once for every replay
        of a choice (:meth:`esojax.ChoiceRule.replay`)."""
        return np.logical_and.reduce(np.isfinite(self.columns), axis=0)

    @functools.cached_property
    def all_finite(self) -> bool:
        return bool(self.finite.all())

    def novelty(self, features) -> np.ndarray:
        """:func:`recording_features` ``(..., F)`` -> novelty scores ``(...)`` (:func:`novelty_scores`)."""
        return novelty_scores(features, self.mean, self.whitening, *self._wide_reference)

    @functools.cached_property
    def _wide_reference(self) -> tuple:
        """The reference widened to float64 and its squared norms, made once: every tuning scores
        its recording against them (4x faster than widening 6 000 recordings per call)."""
        if self.reference is None:
            return None, None
        wide = np.ascontiguousarray(self.reference, np.float64)
        return wide, np.sum(wide**2, axis=-1)

    def rescaled(self, factors) -> Calibration:
        """The calibration of criteria ``factors (4,) · c`` (an estimator moved to a loop's
        units): the predictions scale, their log ratios to the truth do not."""
        factors = np.asarray(factors, np.float64)
        moved = dataclasses.replace(self, predicted=(self.predicted * factors).astype(np.float32))
        # The familiarity score does not move with units: its widened reference is shared, made
        # once on the canonical calibration that every move starts from.
        moved.__dict__["_wide_reference"] = self._wide_reference
        return moved

    # -- persistence

    def save(self, directory: str | Path) -> None:
        def write(f):
            np.savez_compressed(
                f,
                predicted=self.predicted.astype(np.float32),
                log_ratio=self.log_ratio.astype(np.float16),
                mean=self.mean,
                whitening=self.whitening.astype(np.float32),
                held_out=self.held_out,
                **({} if self.reference is None else {"reference": self.reference.astype(np.float16)}),
            )

        atomic_write(Path(directory) / FILE, write)

    def record(self) -> dict:
        """What ``estimator.json`` keeps of it (the arrays are in :data:`FILE`)."""
        return {"file": FILE, "threshold": self.threshold, "info": self.info}

    @classmethod
    def read(cls, directory: str | Path, record: dict) -> Calibration:
        """The calibration that ``estimator.json``'s ``record`` (:meth:`record`) names in ``directory``."""
        missing = [k for k in ("file", "threshold", "info") if k not in record]
        if missing:
            raise ValueError(f"{Path(directory) / 'estimator.json'}: its calibration record lacks {missing}")
        path = Path(directory) / record["file"]
        try:
            with np.load(path) as f:
                arrays = {k: f[k] for k in ("predicted", "log_ratio", "mean", "whitening", "held_out")}
                reference = f["reference"] if "reference" in f.files else None
        except FileNotFoundError:
            raise ValueError(f"{path} is missing: estimator.json records a calibration there") from None
        except Exception as exc:  # zip and npy errors of a damaged file come in several types
            raise ValueError(f"{path} is corrupt or truncated: {exc}") from None
        predicted, log_ratio = arrays["predicted"], arrays["log_ratio"]
        if predicted.ndim != 3 or predicted.shape != log_ratio.shape or predicted.shape[-1] != N_CRITERIA:
            raise ValueError(f"{path} holds predicted {predicted.shape} and log_ratio {log_ratio.shape}")
        return cls(
            predicted=predicted,
            log_ratio=log_ratio,
            mean=arrays["mean"].astype(np.float64),
            whitening=arrays["whitening"].astype(np.float64),
            threshold=float(record["threshold"]),
            held_out=arrays["held_out"],
            info=dict(record["info"]),
            reference=reference,
        )


def calibrate(
    estimator,
    plant: str | Plant,
    *,
    systems: int = 200,
    novelty_systems: int = 1000,
    seed: int = 0,
    progress: bool = False,
) -> Calibration:
    """Measure ``estimator``'s :class:`Calibration` on fresh systems of ``plant``'s family.

    ``systems`` calibration systems (stream ``seed``): their basic experiments (noise seed
    ``seed``), the estimator's criteria of every grid candidate, and the truth of every
    candidate from ``x0`` (one noise realisation per system, ``seed + 1 + i``, shared by its
    candidates); then :func:`familiarity` on ``novelty_systems`` more (stream ``seed + 1``). The
    cost is ``systems · M`` closed loops (M candidates: 1 540 at order 2, 210 at order 1).

    Raises:
      ValueError: an estimator of another design or order than the family's, or a count < 2.
    """
    plant = _family_of(estimator, plant)
    _count("systems", systems)
    axis, index = plant.design.grid(plant.n_lambdas)
    predicted = np.empty((systems, len(index), N_CRITERIA), np.float32)
    true = np.empty((systems, len(index), N_CRITERIA), np.float64)
    for trial in trials(
        plant,
        draw_systems(plant, systems, seed),
        seed,
        axis[index],
        functools.partial(grid_predictions, estimator, axis, index),
        progress=progress,
        desc="calibration",
    ):
        predicted[trial.index], true[trial.index] = trial.predicted, trial.true
    info = {"plant": plant.name, "systems": systems, "seed": seed}
    return from_arrays(predicted, true, familiarity(estimator, plant, novelty_systems, seed + 1), info)


def grid_predictions(estimator, axis: np.ndarray, index: np.ndarray, recordings: Recording):
    """:func:`trials`'s ``predict`` of a calibration: the estimator's criteria ``(M, 4)`` of every
    candidate ``axis[index]`` for system i, every ẑ encoded first in batches."""
    embedded = _embeddings(estimator, recordings.z_hat)

    def predicted(i: int):
        r = recordings[i]
        return estimator.predict_on_grid(embedded[i], axis, index, r.sigma_n, r.x_test0, r.x0)

    return predicted


def from_arrays(predicted, true, familiar: Familiarity, info: dict | None = None) -> Calibration:
    """A :class:`Calibration` from the criteria ``(S, M, 4)`` predicted and simulated on S systems
    of the design grid's M candidates, and :func:`familiarity`'s result."""
    predicted = np.asarray(predicted, np.float32)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ratio = np.log(np.asarray(true, np.float64) / np.maximum(predicted, np.finfo(np.float32).tiny))
    log_ratio = np.where(np.isfinite(ratio), ratio, np.inf).astype(np.float16)  # diverged: unbounded
    return Calibration(predicted, log_ratio, **_familiarity_fields(familiar, dict(info or {})))


def with_familiarity(calibration: Calibration, familiar: Familiarity) -> Calibration:
    """``calibration`` with the familiarity score ``familiar`` (:func:`familiarity`)."""
    return dataclasses.replace(calibration, **_familiarity_fields(familiar, calibration.info))


def _familiarity_fields(familiar: Familiarity, info: dict) -> dict:
    """The :class:`Calibration` fields ``familiar`` sets, ``info`` recording its size and shrinkage."""
    return {
        "mean": familiar.mean,
        "whitening": familiar.whitening,
        "threshold": familiar.threshold,
        "held_out": familiar.held_out,
        "reference": familiar.reference,
        "info": info
        | {
            "novelty_systems": len(familiar.held_out),
            "shrinkage": familiar.shrinkage,
            "novelty_score": "mean" if familiar.reference is None else "nearest",
        },
    }


def familiarity(estimator, plant: str | Plant, systems: int = 1000, seed: int = 1) -> Familiarity:
    """The familiarity score of ``estimator`` on ``plant``'s family: the :func:`recording_features`
    of the basic experiments of ``2 · systems`` fresh systems (stream ``seed``), the first half
    fitting the score and the second setting its threshold (:func:`novelty_model`)."""
    plant = _family_of(estimator, plant)
    _count("novelty_systems", systems)
    features = basic_features(estimator, plant, draw_systems(plant, 2 * systems, seed), seed)
    return novelty_model(features[:systems], features[systems:])


def basic_recordings(plant: Plant, systems, seed: int) -> Recording:
    """The basic experiments of ``systems``, one batch (loop i's noise from ``(seed, i)``):
    ``z_hat (S, T, n + 1)``, ``sigma_n (S,)``, ``x_test0 (S, n)``, ``x0 (S, n)``."""
    params = np.stack([s.params for s in systems])
    x_test0 = np.stack([s.x_test0 for s in systems])
    sigma = np.array([s.sigma_n for s in systems])
    basic = bandwidth(plant.design.basic_omega0, plant.order)
    z = simulate(plant, params, basic, x_test0, sigma_n=sigma, seed=seed).z_hat
    return Recording(z, sigma, x_test0, np.stack([s.x0 for s in systems]))


def basic_experiments(plant: Plant, systems, seed: int) -> tuple[np.ndarray, ...]:
    """:func:`basic_recordings` as the tuple ``(z_hat, sigma_n, x_test0, x0)``."""
    return tuple(basic_recordings(plant, systems, seed))


class Trial(NamedTuple):
    """One system of :func:`trials`: its ``index``, the ``system``, its basic experiment
    ``recording``, what ``predict`` made of it, and ``true (L, 4)`` float64, the simulated
    criteria of the final experiment of every Λ asked for."""

    index: int
    system: object
    recording: Recording
    predicted: object
    true: np.ndarray


def trials(plant: Plant, systems, seed: int, lambdas: np.ndarray, predict, *, progress=False, desc="systems"):
    """The protocol a calibration and a tuning study share (docs/method.md §8.1): the basic
    experiments of every system (one batch, noise ``(seed, i)``); then, system by system,
    ``predict``'s predictions from its basic experiment, and the truth of every Λ of ``lambdas
    (L, n + 1)`` in its final experiment from ``x0``, one noise realisation (``seed + 1 + i``)
    shared by them all (common random numbers).

    ``predict(recordings)``: given the batch of :class:`Recording`, a function of the system's
    index that predicts (the estimator's criteria of every grid candidate, say); it sees the
    whole batch first, so it may encode every ẑ at once. Yields a :class:`Trial` per system."""
    from tqdm.auto import tqdm

    recordings = basic_recordings(plant, systems, seed)
    predicted = predict(recordings)
    bar = tqdm(systems, desc=desc, unit="system", disable=None if progress else True)
    for i, s in enumerate(bar):
        made = predicted(i)
        true = simulate(
            plant, s.params, lambdas, s.x0, sigma_n=s.sigma_n, seed=seed + 1 + i, common_noise=True
        ).criteria_array.astype(np.float64)
        yield Trial(i, s, recordings[i], made, true)


def basic_features(estimator, plant: Plant, systems, seed: int) -> np.ndarray:
    """``(S, F)`` :func:`recording_features` of the basic experiments of ``systems``."""
    recordings = basic_recordings(plant, systems, seed)
    return recording_features(estimator, recordings, embedding=_embeddings(estimator, recordings.z_hat))


def recording_features(estimator, z_hat, sigma_n=None, x_test0=None, x0=None, embedding=None) -> np.ndarray:
    """What the familiarity score compares, ``(..., F)``: the encoder's embedding ``(..., E)`` (made
    from ``z_hat (..., T, n + 1)`` unless given), each scaled ẑ channel's mean, spread, low and high
    over time ``(..., 4 (n + 1))`` (an amplitude or offset the estimator never saw, which a
    saturating ReLU embedding may not show), and the scaled ``[σn, x_test0, x0]`` ``(..., 2n + 1)``.

    ``z_hat`` may be a :class:`Recording` (one, or a batch), the other fields then left out."""
    if isinstance(z_hat, Recording):
        z_hat, sigma_n, x_test0, x0 = z_hat
    scaler = estimator.scaler
    if embedding is None:
        embedding = _embeddings(estimator, np.asarray(z_hat))
    z = np.asarray(scaler.z_hat(z_hat), np.float64)
    stats = [z.mean(axis=-2), z.std(axis=-2), z.min(axis=-2), z.max(axis=-2)]
    extras = np.asarray(scaler.extras(sigma_n, x_test0, x0), np.float64)
    return np.concatenate([np.asarray(embedding, np.float64), *stats, extras], axis=-1)


def _embeddings(estimator, z: np.ndarray, batch: int = 256) -> np.ndarray:
    if z.ndim == 2:
        return np.asarray(estimator.embed(z))
    return np.concatenate([np.asarray(estimator.embed(z[a : a + batch])) for a in range(0, len(z), batch)])


def _family_of(estimator, plant) -> Plant:
    plant = get_plant(plant)
    what = f"the estimator of {estimator.plant!r}"
    plant.design.require_same(estimator.design, what, f"plant {plant.name!r}")
    if estimator.order != plant.order:
        raise ValueError(f"{what} is of order {estimator.order}, plant {plant.name!r} of {plant.order}")
    return plant


def _count(name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 2:
        raise ValueError(f"{name} must be an integer >= 2, got {value!r}")


def novelty_model(features: np.ndarray, held_out: np.ndarray) -> Familiarity:
    """The :class:`Familiarity` score from :func:`recording_features` ``(N, F)`` of the family's
    recordings and ``(H, F)`` of others.

    Each feature is standardised (one that never moved keeps unit scale) and their correlation
    shrunk towards the identity; the shrinkage is the one of :data:`SHRINKAGES` under which a
    Gaussian fitted to one half of ``features`` gives the other half the highest likelihood
    (both ways round). The whitening is the inverse square root of the shrunk correlation after
    the standardisation; the ``N`` whitened recordings are the reference a score measures the
    distance to the nearest of (:func:`novelty_scores`), and the threshold is the ``1 -
    FALSE_ALARM`` quantile of the ``H`` held-out scores."""
    e = np.asarray(features, np.float64)
    halves = (e[: len(e) // 2], e[len(e) // 2 :])
    fits = [_gaussian(half, SHRINKAGES) for half in halves]
    likelihood = [
        sum(_log_likelihood(other, *fit[j]) for fit, other in zip(fits, halves[::-1], strict=True))
        for j in range(len(SHRINKAGES))
    ]
    shrinkage = SHRINKAGES[int(np.argmax(likelihood))] if len(e) >= 4 else SHRINKAGES[0]
    ((mean, spread, values, vectors),) = _gaussian(e, (shrinkage,))
    whitening = np.diag(1.0 / spread) @ vectors @ np.diag(values**-0.5) @ vectors.T
    # Rounded as it is stored, so the held-out scores are those a reloaded calibration gives.
    reference = ((e - mean) @ whitening).astype(np.float16)
    scores = novelty_scores(held_out, mean, whitening, reference)
    threshold = float(np.quantile(scores, 1 - FALSE_ALARM))
    return Familiarity(mean, whitening, threshold, scores, shrinkage, reference)


def novelty_scores(
    features, mean, whitening, reference=None, reference_norms=None, chunk: int = 1024
) -> np.ndarray:
    """The novelty ``(...)`` of :func:`recording_features` ``(..., F)``: the mean square over the
    F whitened features of the difference to the nearest of the ``reference (R, F)`` recordings
    (to ``mean`` where ``reference`` is ``None``); ``inf`` for a recording with a non-finite
    feature (one that diverged).

    The nearest recording, not the mean: a family's recordings fill a curved, clustered set
    whose Gaussian ellipsoid also holds another family's recordings that lie between its
    clusters (docs/method.md §8.2). ``reference_norms (R,)``: the squared norms of the reference
    recordings, where the caller keeps them (a :class:`Calibration` does)."""
    with np.errstate(invalid="ignore", over="ignore"):  # a diverged recording's inf and NaN
        white = (np.asarray(features, np.float64) - mean) @ whitening
        if reference is None:
            score = np.mean(white**2, axis=-1)
        else:
            ref = np.asarray(reference, np.float64)
            norms = np.sum(ref**2, axis=-1) if reference_norms is None else reference_norms
            flat = white.reshape(-1, white.shape[-1])
            nearest = [
                # ref @ rows.T, not rows @ ref.T: 30x faster for one recording (BLAS's layout).
                np.min(norms[:, None] - 2 * ref @ rows.T, axis=0) + np.sum(rows**2, axis=-1)
                for rows in np.array_split(flat, max(1, -(-len(flat) // chunk)))
            ]
            score = np.maximum(np.concatenate(nearest), 0.0).reshape(white.shape[:-1]) / white.shape[-1]
    return np.where(np.isfinite(score), score, np.inf)  # a diverged recording: unlike any


def _gaussian(e: np.ndarray, shrinkages) -> list[tuple]:
    """``(mean, spread, eigenvalues, eigenvectors)`` of the standardised, shrunk correlation of
    ``e (N, F)``, one for each shrinkage."""
    mean = e.mean(axis=0)
    spread = e.std(axis=0)
    spread = np.where(spread > 1e-9 * max(spread.max(), 1e-300), spread, 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):  # a feature that never moved: nan, then 0
        corr = np.corrcoef((e - mean) / spread, rowvar=False) if len(e) > 1 else np.eye(e.shape[1])
    corr = np.nan_to_num(corr)
    eye = np.eye(len(corr))
    return [(mean, spread, *np.linalg.eigh((1 - s) * corr + s * eye)) for s in shrinkages]


def _log_likelihood(x: np.ndarray, mean, spread, values, vectors) -> float:
    """The mean Gaussian log-likelihood of ``x (N, F)`` (up to a constant)."""
    y = ((x - mean) / spread) @ vectors
    return float(
        np.mean(-0.5 * np.sum(y**2 / values, -1)) - 0.5 * np.sum(np.log(values)) - np.sum(np.log(spread))
    )


def check_level(level, name: str = "level") -> float:
    """``level`` as a float in (0, 1), or one line naming it ``name``."""
    if isinstance(level, bool) or not isinstance(level, int | float) or not 0.0 < level < 1.0:
        raise ValueError(f"{name} must be a number in (0, 1), got {level!r}")
    return float(level)


def risk_factors(calibration: Calibration, alpha: np.ndarray, q: float) -> np.ndarray:
    """``(M,)`` each candidate's ``q``-quantile over the calibration systems of J_true / J_pred
    under the weights ``alpha (4,)`` (``inf`` where more than ``1 - q`` of them diverged)."""
    ratio = _j_ratio(
        calibration.predicted.astype(np.float64), calibration.log_ratio.astype(np.float64), alpha
    )
    return np.quantile(ratio, check_level(q, "risk"), axis=0, method="inverted_cdf")


def conformal_bounds(scores: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    """Split-conformal, equal-tailed bounds of ``scores (S, ...)``: the ``⌊(S + 1)·a/2⌋``-th
    smallest and the ``⌈(S + 1)·(1 − a/2)⌉``-th smallest (a = 1 − level) of each column, so a
    fresh exchangeable score falls between them with probability at least ``level``; ``-inf``
    / ``+inf`` where S is too small for that order statistic.
    """
    s = np.sort(np.asarray(scores, np.float64), axis=0)
    n = len(s)
    low_rank, high_rank = _ranks(n, level)
    low = s[low_rank - 1] if low_rank >= 1 else np.full(s.shape[1:], -np.inf)
    high = s[high_rank - 1] if high_rank <= n else np.full(s.shape[1:], np.inf)
    return low, high


def bounded(n: int, level: float) -> bool:
    """Whether ``n`` scores bound :func:`conformal_bounds` at ``level`` on both sides."""
    low_rank, high_rank = _ranks(n, level)
    return low_rank >= 1 and high_rank <= n


def _ranks(n: int, level: float) -> tuple[int, int]:
    """The 1-based ranks of :func:`conformal_bounds`'s order statistics among ``n`` scores."""
    a = 1.0 - check_level(level)
    # Rounded to 1e-9 first: 1 - 0.9 is a hair under 0.1 in binary.
    return math.floor((n + 1) * a / 2 + 1e-9), math.ceil((n + 1) * (1 - a / 2) - 1e-9)


def slow_corner(cands: np.ndarray) -> np.ndarray:
    """``(M,)`` bool: the candidates of ``cands (M, n + 1)`` with every eigenvalue but at most one
    at the grid's slowest value. They are observers slower than the loop, where the estimator's
    error is several times its error elsewhere (a basic experiment at −6.25·k says least about
    them), so the intervals are calibrated on these choices apart from the rest (docs/method.md §8.1)."""
    cands = np.asarray(cands, np.float64)
    return np.isclose(cands, cands.max()).sum(axis=-1) >= cands.shape[-1] - 1


def class_scores(
    scores: np.ndarray, chosen: np.ndarray, cands: np.ndarray, at: int, level: float
) -> np.ndarray:
    """The rows of ``scores`` (:func:`choice_scores` of ``chosen (S,)``) an interval at candidate
    ``at`` is made from: for a choice in the slow corner (:func:`slow_corner`) those of the
    calibration's choices there, so that it holds the truth at its rate there and not only over
    every choice (Mondrian split-conformal); for any other choice, and where the corner holds fewer
    than :data:`MIN_CLASS` choices or too few to bound the interval at ``level``, all of them."""
    slow = slow_corner(cands)
    there = slow[chosen[chosen >= 0]]
    n = int(there.sum())
    return scores[there] if slow[at] and n >= MIN_CLASS and bounded(n, level) else scores


def choice_scores(calibration: Calibration, best: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """The conformity scores of the choices ``best (S,)`` (one candidate per calibration system,
    ``-1`` for a system with none feasible, left out): ``(S', 5)`` the log ratios of the four
    criteria and of J under the weights ``alpha (4,)``."""
    keep = best >= 0
    rows = np.flatnonzero(keep)
    pred = calibration.predicted[rows, best[keep]].astype(np.float64)
    ratio = calibration.log_ratio[rows, best[keep]].astype(np.float64)
    return np.concatenate([ratio, np.log(_j_ratio(pred, ratio, alpha))[:, None]], axis=1)


def _j_ratio(pred: np.ndarray, log_ratio: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """J_true / J_pred ``(...)`` under ``alpha`` from predictions and log ratios ``(..., 4)``;
    ``inf`` where the loop diverged (:func:`esojax.criteria.finite_cost`)."""
    with np.errstate(over="ignore", invalid="ignore"):  # inf · 0 of a diverged loop: inf after all
        true = pred * np.exp(log_ratio)
        return finite_cost(true, alpha) / np.maximum(pred @ alpha, np.finfo(np.float64).tiny)
