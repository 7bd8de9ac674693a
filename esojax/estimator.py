"""The neural performance estimator (docs/method.md §3): basic experiment + Λ -> four criteria.

The model is factorised so tuning can run the expensive convolutional encoder once per
basic experiment and the cheap head over thousands of candidate Λ:

    embedding = encode(ẑ_test)                      (..., E)
    criteria  = head(embedding, Λ, [σn, x_test0, x0])

Permutation invariance over λ is built in: one MLP, shared by the n + 1 eigenvalues λi, whose
outputs are summed. The order n of the plant family (2, or 1: docs/method.md §1.1) sets the
shapes: ẑ ``(T, n + 1)``, Λ ``(n + 1,)``, x_test0 and x0 ``(n,)``; the weights are the same
architecture either way.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization
from numpy.typing import ArrayLike

from esojax import checks, parallel
from esojax.criteria import CRITERIA
from esojax.design import Design
from esojax.io import atomic_write, require_format
from esojax.normalisation import CriteriaNormaliser
from esojax.plants import Plant, get_plant
from esojax.trust import Calibration
from esojax.units import CANONICAL, LoopUnits

__all__ = [
    "FORMAT_VERSION",
    "MODEL_PRESETS",
    "Estimator",
    "InputScaler",
    "PerformanceEstimator",
    "attach_calibration",
    "build_model",
    "init_params",
    "load_estimator",
    "predict_criteria",
    "predict_criteria_on_grid",
    "read_estimator",
]

#: The layout of ``estimator.json`` this esojax writes and reads, recorded as its ``"format"``. A
#: record of any other format, or of none (written before formats were recorded), is refused.
FORMAT_VERSION = 1

# --------------------------------------------------------------------------- normalisation


@dataclasses.dataclass(frozen=True)
class InputScaler:
    """Linear maps of every input to about [0, 1]: the family's ranges, ẑ by training statistics.

    Attributes:
      z_low, z_high: ``(n + 1,)`` per-channel 0.1 % and 99.9 % quantiles of the training ẑ
        (quantiles rather than extremes: a few fast transients would squeeze the rest).
      sigma_max: top of the plant's σn range.
      x_low, x_high: its x0 range, one for every state; or ``(n,)``, one per state (an estimator
        moved to another loop's units, :meth:`in_units`, where x2 scales unlike x1).
      lambda_low, lambda_high: the design's λ bounds.
    """

    z_low: tuple[float, ...]
    z_high: tuple[float, ...]
    sigma_max: float
    x_low: float | tuple[float, ...]
    x_high: float | tuple[float, ...]
    lambda_low: float
    lambda_high: float

    @classmethod
    def fit(cls, plant: Plant, z_hat_train: np.ndarray, max_rows: int = 20_000) -> InputScaler:
        rows = z_hat_train[: min(len(z_hat_train), max_rows)]
        flat = np.asarray(rows, np.float64).reshape(-1, plant.n_lambdas)
        low, high = np.quantile(flat, [0.001, 0.999], axis=0)
        high = np.where(high - low > 1e-12 * np.maximum(np.abs(low), 1.0), high, low + 1.0)  # a flat channel
        lam_low, lam_high = plant.design.lambda_bounds
        return cls(
            tuple(low.tolist()),
            tuple(high.tolist()),
            float(plant.sigma_n_range[1]),
            float(plant.x0_range[0]),
            float(plant.x0_range[1]),
            lam_low,
            lam_high,
        )

    @classmethod
    def from_dict(cls, d: Mapping) -> InputScaler:
        """Inverse of ``dataclasses.asdict`` after a JSON round trip (lists back to tuples).

        Raises:
          ValueError: a field missing or unknown, named.
        """
        try:
            return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})
        except TypeError as exc:
            raise ValueError(f"malformed input scaler record: {exc}") from None

    @property
    def order(self) -> int:
        """The plant order n of the ẑ ``(..., n + 1)`` it scales."""
        return len(self.z_low) - 1

    def in_units(self, units: LoopUnits) -> InputScaler:
        """This canonical scaler for raw inputs in ``units``' loop units: the same normalised
        inputs from the loop's ẑ, λ, σn and states as from their canonical values."""
        z, n = units.z_scales, units.order
        x_low = np.broadcast_to(np.asarray(self.x_low, np.float64), (n,))
        x_high = np.broadcast_to(np.asarray(self.x_high, np.float64), (n,))
        return InputScaler(
            tuple((np.asarray(self.z_low) * z).tolist()),
            tuple((np.asarray(self.z_high) * z).tolist()),
            self.sigma_max * units.x_scale,
            tuple((x_low * z[:n]).tolist()),
            tuple((x_high * z[:n]).tolist()),
            self.lambda_low * units.s,
            self.lambda_high * units.s,
        )

    def outside_ranges(self, sigma_n: float, x_test0, x0) -> list[str]:
        """Which of a basic experiment's ``sigma_n``, ``x_test0 (n,)`` and ``x0 (n,)`` lie outside
        the ranges the estimator was trained on (``σn`` in ``[0, sigma_max]``, each state in
        ``[x_low, x_high]``), each as a phrase naming the value and its range; ``[]`` inside."""
        n = self.order
        low = np.broadcast_to(np.asarray(self.x_low, np.float64), (n,))
        high = np.broadcast_to(np.asarray(self.x_high, np.float64), (n,))
        slack = 1e-6 * (high - low)  # a value stored at the range's end reads back inside it
        found = []
        if sigma_n > self.sigma_max * (1 + 1e-6):
            found.append(f"sigma_n = {sigma_n:.4g} above the training range's top {self.sigma_max:.4g}")
        for name, x in (("x_test0", x_test0), ("x0", x0)):
            x = np.asarray(x, np.float64).reshape(n)
            if ((x < low - slack) | (x > high + slack)).any():
                ranges = [f"[{a:.4g}, {b:.4g}]" for a, b in zip(low, high, strict=True)]
                span = f"{ranges[0]} of each state" if len(set(ranges)) == 1 else ", ".join(ranges)
                found.append(f"{name} = {np.round(x, 4).tolist()} outside the training range {span}")
        return found

    def z_hat(self, z):
        low, high = jnp.asarray(self.z_low), jnp.asarray(self.z_high)
        return (jnp.asarray(z, jnp.float32) - low) / (high - low)

    def lambdas(self, lam):
        lo, hi = self.lambda_low, self.lambda_high
        return (jnp.asarray(lam, jnp.float32) - lo) / (hi - lo)

    def extras(self, sigma_n, x_test0, x0):
        """``[σn, x_test0 (..., n), x0 (..., n)]`` -> ``(..., 2n + 1)``."""
        if isinstance(self.x_low, tuple):  # one range per state
            low = jnp.asarray(self.x_low, jnp.float32)
            span = jnp.asarray(np.subtract(self.x_high, self.x_low), jnp.float32)
        else:
            low, span = self.x_low, self.x_high - self.x_low
        sigma = jnp.asarray(sigma_n, jnp.float32)[..., None] / self.sigma_max
        xt = (jnp.asarray(x_test0, jnp.float32) - low) / span
        x0 = (jnp.asarray(x0, jnp.float32) - low) / span
        shape = jnp.broadcast_shapes(sigma.shape[:-1], xt.shape[:-1], x0.shape[:-1])
        parts = [jnp.broadcast_to(a, shape + a.shape[-1:]) for a in (sigma, xt, x0)]
        return jnp.concatenate(parts, axis=-1)


# --------------------------------------------------------------------------- model


class PartsDense(nn.Module):
    """``nn.Dense`` of the concatenation of ``parts``, computed part by part.

    Same parameters (kernel ``(Σ d_i, features)``, bias) and initialisation as ``nn.Dense``
    on the concatenated input, but each part is multiplied at its own leading shape before
    the results broadcast together: a part shared by K rows (an experiment's embedding over
    its K candidate Λ) is multiplied once, not K times.
    """

    features: int

    @nn.compact
    def __call__(self, *parts):
        sizes = [p.shape[-1] for p in parts]
        kernel = self.param("kernel", nn.initializers.lecun_normal(), (sum(sizes), self.features))
        bias = self.param("bias", nn.initializers.zeros_init(), (self.features,))
        offsets = np.cumsum([0] + sizes)
        out = bias
        for part, a, b in zip(parts, offsets[:-1], offsets[1:], strict=True):
            out = out + part @ kernel[a:b]
        return out


class Mlp(nn.Module):
    """Dense + ReLU layers; several inputs are concatenated (see :class:`PartsDense`)."""

    features: Sequence[int]

    @nn.compact
    def __call__(self, *parts):
        x = nn.relu(PartsDense(self.features[0], name="Dense_0")(*parts))
        for i, width in enumerate(self.features[1:], start=1):
            x = nn.relu(nn.Dense(width, name=f"Dense_{i}")(x))
        return x


def _max_pool_2(x):
    """Max over adjacent pairs along the time axis of ``(B, T, C)``, a trailing odd sample dropped.

    The values of ``nn.max_pool(x, (2,), strides=(2,))``; as a reshape and a max its gradient
    is a compare and select, far cheaper on a CPU than the windowed op's select-and-scatter.
    """
    t = x.shape[-2] // 2 * 2
    return x[:, :t].reshape(x.shape[0], t // 2, 2, x.shape[-1]).max(axis=2)


class PerformanceEstimator(nn.Module):
    """The docs/method.md §3.2 architecture, sizes configurable (``model=paper`` is the paper's).

    Attributes:
      conv_features: filters of the Conv1D(kernel 3) + ReLU + MaxPool(2) stages.
      embedding: width of the Dense layer after the flattened convolutions.
      lambda_features, extras_features: the two Dense layers of the Λ and noise blocks.
      head_features: hidden Dense layers of the head (then Dense 4 + sigmoid).
    """

    conv_features: Sequence[int] = (8, 16, 32, 64, 128, 256, 512, 1024)
    embedding: int = 512
    lambda_features: Sequence[int] = (128, 128)
    extras_features: Sequence[int] = (64, 64)
    head_features: Sequence[int] = (512, 256)

    def setup(self):
        self.convs = [nn.Conv(f, (3,), padding="SAME") for f in self.conv_features]
        self.encoder_out = nn.Dense(self.embedding)
        self.lambda_block = Mlp(self.lambda_features)
        self.extras_block = Mlp(self.extras_features)
        self.head_hidden = Mlp(self.head_features)
        self.head_out = nn.Dense(len(CRITERIA))

    def encode(self, z_hat):
        """Normalised ẑ ``(..., T, n + 1)`` -> embedding ``(..., E)``."""
        batch = z_hat.shape[:-2]
        x = z_hat.reshape((-1,) + z_hat.shape[-2:])
        for conv in self.convs:
            x = nn.relu(conv(x))
            # A short record (a design with few samples) stops halving at length 1.
            x = _max_pool_2(x) if x.shape[-2] >= 2 else x
        x = nn.relu(self.encoder_out(x.reshape(x.shape[0], -1)))
        return x.reshape(batch + x.shape[-1:])

    def head(self, embedding, lambdas, extras):
        """Embedding ``(..., E)``, normalised Λ ``(..., n + 1)`` and extras ``(..., 2n + 1)`` -> ``(..., 4)``.

        Outputs are the normalised criteria, in (0, 1); leading axes broadcast.
        """
        # Shared over λi and summed; sorting first makes the sum's rounding order-free too,
        # so the output is exactly (bit for bit) invariant to permuting Λ.
        lam = self.lambda_block(jnp.sort(lambdas, axis=-1)[..., None]).sum(axis=-2)
        return self._decode(embedding, lam, extras)

    def head_on_grid(self, embedding, axis, index, extras):
        """:meth:`head` for the candidates ``axis[index]``: ``axis (m,)`` normalised values,
        ``index (M, n + 1)`` ascending positions in it -> ``(M, 4)``.

        The λ block runs on the m values once instead of on (n + 1) M eigenvalues.
        """
        lam = self.lambda_block(axis[:, None])[index].sum(axis=-2)
        return self._decode(embedding, lam, extras)

    def _decode(self, embedding, lam, extras):
        return nn.sigmoid(self.head_out(self.head_hidden(embedding, lam, self.extras_block(extras))))

    def __call__(self, z_hat, lambdas, extras):
        return self.head(self.encode(z_hat), lambdas, extras)


MODEL_PRESETS = {
    "paper": {},
    # Same structure, convolutions capped at 128 filters: ~10x cheaper to train on a CPU.
    "lean": {"conv_features": (8, 16, 32, 64, 128, 128, 128, 128), "embedding": 256},
    "tiny": {
        "conv_features": (4, 8),
        "embedding": 16,
        "lambda_features": (8, 8),
        "extras_features": (8, 8),
        "head_features": (16,),
    },
}


def build_model(spec: Mapping) -> PerformanceEstimator:
    """A model from a preset name or an explicit mapping of :class:`PerformanceEstimator` fields."""
    if isinstance(spec, str):
        if spec not in MODEL_PRESETS:
            raise ValueError(f"unknown model {spec!r}; presets: {sorted(MODEL_PRESETS)}")
        spec = MODEL_PRESETS[spec]
    return PerformanceEstimator(**{k: tuple(v) if isinstance(v, list) else v for k, v in spec.items()})


# --------------------------------------------------------------------------- the user-facing object


@dataclasses.dataclass(frozen=True)
class Estimator:
    """A trained estimator for one plant family: model, weights, normalisation and design.

    ``predict`` takes raw inputs in original units and returns criteria in original units.

    Attributes:
      plant: the family's name. model_spec: :class:`PerformanceEstimator` fields.
      scaler: input scaling; criteria_normaliser: the output map (fitted on the training split).
      design: the experiment design of the data it was trained on: it reads ẑ ``(T, n + 1)`` of
        that design's basic experiment only (n: :attr:`order`, the family's).
      smooth: the blur ``esojax.tune`` uses with this estimator unless told otherwise (grid
        steps, docs/method.md §4.2); 0, the plain arg-min, for estimators that record none.
      calibration: what ``esojax.tune``'s intervals and familiarity need (:mod:`esojax.trust`,
        docs/method.md §8); ``None`` for an estimator that carries none.
    """

    plant: str
    model_spec: dict
    scaler: InputScaler
    params: dict
    criteria_normaliser: CriteriaNormaliser
    design: Design
    info: dict = dataclasses.field(default_factory=dict)
    smooth: float = 0.0
    calibration: Calibration | None = dataclasses.field(default=None, compare=False, repr=False)
    #: The weights placed whole on each device set ``predict_rows`` has split rows over: a cache
    #: the object owns from construction (its contents change, the frozen fields never do).
    _replicas: dict = dataclasses.field(default_factory=dict, init=False, compare=False, repr=False)

    @property
    def model(self) -> PerformanceEstimator:
        return build_model(self.model_spec)

    @property
    def order(self) -> int:
        """The order n of the plant family it was trained on (ẑ has n + 1 channels)."""
        return self.scaler.order

    def embed(self, z_hat_test) -> jax.Array:
        """ẑ ``(..., T, n + 1)`` -> embedding ``(..., E)``: the once-per-experiment part."""
        return _embed(self.model, self.scaler, self.params, z_hat_test)

    def predict_from_embedding(self, embedding, lambdas, sigma_n, x_test0, x0) -> jax.Array:
        """Criteria ``(..., 4)`` in original units, broadcasting over the leading axes."""
        args = (embedding, lambdas, sigma_n, x_test0, x0)
        return predict_criteria(self.model, self.scaler, self.criteria_normaliser, self.params, *args)

    def predict_on_grid(self, embedding, axis, index, sigma_n, x_test0, x0) -> jax.Array:
        """Criteria ``(M, 4)`` of the candidates ``axis[index]`` (``axis (m,)`` λ values, ``index
        (M, n + 1)`` ascending positions): :meth:`predict_from_embedding` with the λ block run once
        per axis value."""
        args = (embedding, axis, index, sigma_n, x_test0, x0)
        return predict_criteria_on_grid(self.model, self.scaler, self.criteria_normaliser, self.params, *args)

    def predict_rows(
        self, z_hat_test, lambdas, sigma_n, x_test0, x0, *, size: int | None = None, devices: str = "all"
    ) -> np.ndarray:
        """Criteria (original units) of N experiments, each with its Λ or a group of K Λ.

        ``z_hat_test (N, T, n + 1)``, ``lambdas (N, n + 1)`` or ``(N, K, n + 1)``, ``sigma_n (N,)``,
        ``x_test0``, ``x0`` ``(N, n)`` -> ``(N, 4)`` or ``(N, K, 4)``; ẑ is encoded once per row.
        The rows are split over this process's :func:`esojax.parallel.compute_devices`
        (``devices``; by default all: a forward pass does gain from both CPU devices of a
        2-core machine, 1.2-1.3x, where a train step loses), padded to ``size`` (default N)
        rounded up to a whole number per device: batches padded to one size compile once.
        """
        mesh = parallel.data_mesh(devices, local=True)
        n = len(sigma_n)
        rows = parallel.pad_batch(
            (z_hat_test, lambdas, sigma_n, x_test0, x0), -(-max(n, size or n) // mesh.size) * mesh.size
        )
        params = self.params
        if mesh.size > 1:
            split = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec(parallel.BATCH_AXIS))
            rows = jax.device_put(rows, split)
            params = self.replicated_params(mesh)
        out = _predict_rows(self.model, self.scaler, self.criteria_normaliser, params, *rows)
        return np.asarray(out)[:n]

    def replicated_params(self, mesh: jax.sharding.Mesh):
        """The weights held whole by each device of ``mesh``, made once per device set."""
        key = tuple(d.id for d in mesh.devices.flat)
        if key not in self._replicas:
            whole = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec())
            self._replicas[key] = jax.device_put(self.params, whole)
        return self._replicas[key]

    def predict(
        self, z_hat_test: ArrayLike, lambdas: ArrayLike, sigma_n: float, x_test0: ArrayLike, x0: ArrayLike
    ) -> dict[str, np.ndarray]:
        """docs/method.md §3.2: criteria (original units) for Λ ``(..., n + 1)``, broadcasting over a
        batch of Λ.

        ``z_hat_test (T, n + 1)`` (or batched ``(..., T, n + 1)``; T = 1000 and n = 2 at the paper's
        design), ``sigma_n`` scalar, ``x_test0``, ``x0`` ``(n,)``. Returns ``{criterion: (...)}``.

        Raises:
          ValueError: naming the argument for wrong shapes, NaN/inf or λ ≥ 0.
        """
        n = self.order
        z = checks.finite_array("z_hat_test", z_hat_test, (self.design.n_samples, n + 1))
        lam = checks.hurwitz_lambdas(lambdas, size=n + 1)
        sigma = checks.non_negative("sigma_n", sigma_n)
        xt = checks.finite_array("x_test0", x_test0, (n,))
        x0_ = checks.finite_array("x0", x0, (n,))
        out = np.asarray(self.predict_from_embedding(self.embed(z), lam, sigma, xt, x0_))
        return {name: out[..., i] for i, name in enumerate(CRITERIA)}

    def in_units(self, units: LoopUnits, plant: Plant) -> Estimator:
        """This canonical-design estimator as one of ``plant``'s family in ``units`` (docs/method.md
        §7.4): the same weights, with inputs and criteria scaled so that its predictions in the
        loop's units are this estimator's canonical ones mapped through ``units`` (to float32
        rounding). ``plant``'s design must be the canonical one in ``units``
        (:meth:`~esojax.units.LoopUnits.require_design`); the result carries it.

        Raises:
          ValueError: naming the field, an estimator not of the canonical design or of another
            order than ``units``, or a ``plant`` whose design is not ``units.design()``.
        """
        CANONICAL.require_same(self.design, f"the estimator of {self.plant!r}", "the canonical design")
        if self.order != units.order or plant.order != units.order:
            raise ValueError(
                f"the estimator of {self.plant!r} is of order {self.order}, plant {plant.name!r} of "
                f"order {plant.order}, the loop units of order {units.order}: all three must agree"
            )
        units.require_design(plant.design, f"plant {plant.name!r}")
        return dataclasses.replace(
            self,
            plant=plant.name,
            scaler=self.scaler.in_units(units),
            criteria_normaliser=self.criteria_normaliser.rescaled(units.criteria_scales),
            design=plant.design,
            info={"in_units_of": self.plant, "units": dataclasses.asdict(units), "from_info": self.info},
            # Of the canonical family: the moved estimator's intervals are the universal family's.
            calibration=self.calibration and self.calibration.rescaled(units.criteria_scales),
        )

    # -- persistence: one msgpack of weights + one JSON of everything else.

    def save(self, directory: str | Path) -> None:
        directory = Path(directory)
        meta = {
            "format": FORMAT_VERSION,
            "plant": self.plant,
            "model": self.model_spec,
            "scaler": dataclasses.asdict(self.scaler),
            "criteria_normaliser": self.criteria_normaliser.to_dict(),
            "design": self.design.to_dict(),
            "info": self.info,
        } | ({"smooth": self.smooth} if self.smooth else {})
        if self.calibration is not None:
            self.calibration.save(directory)
            meta["calibration"] = self.calibration.record()
        atomic_write(directory / "params.msgpack", lambda f: f.write(serialization.to_bytes(self.params)))
        atomic_write(directory / "estimator.json", lambda f: f.write(json.dumps(meta, indent=2).encode()))


# Normalisation inside the jitted functions: run eagerly, each of its small ops is a compilation
# of its own at every start-up (17 of the 48 in an `esojax tune` run, measured).
@functools.partial(jax.jit, static_argnums=(0, 1))
def _embed(model, scaler, params, z_hat):
    return model.apply({"params": params}, scaler.z_hat(z_hat), method=PerformanceEstimator.encode)


@functools.partial(jax.jit, static_argnums=(0, 1, 2))
def predict_criteria(model, scaler, normaliser, params, embedding, lambdas, sigma_n, x_test0, x0):
    """:meth:`Estimator.predict_from_embedding` as a pure, differentiable function of its raw
    inputs (``esojax.tune(refine=True)`` descends its gradient in Λ)."""
    lam, extras = scaler.lambdas(lambdas), scaler.extras(sigma_n, x_test0, x0)
    y = model.apply({"params": params}, embedding, lam, extras, method=PerformanceEstimator.head)
    return normaliser.denormalise(y)


@functools.partial(jax.jit, static_argnums=(0, 1, 2))
def _predict_rows(model, scaler, normaliser, params, z_hat, lambdas, sigma_n, x_test0, x0):
    embedding = model.apply({"params": params}, scaler.z_hat(z_hat), method=PerformanceEstimator.encode)
    extras = scaler.extras(sigma_n, x_test0, x0)
    if lambdas.ndim == 3:  # a group of Λ per row
        embedding, extras = embedding[:, None], extras[:, None]
    y = model.apply(
        {"params": params}, embedding, scaler.lambdas(lambdas), extras, method=PerformanceEstimator.head
    )
    return normaliser.denormalise(y)


@functools.partial(jax.jit, static_argnums=(0, 1, 2))
def predict_criteria_on_grid(model, scaler, normaliser, params, embedding, axis, index, sigma_n, x_test0, x0):
    """:meth:`Estimator.predict_on_grid` as a pure function of its raw inputs (the weights
    given, e.g. :meth:`Estimator.replicated_params` for candidates split over devices)."""
    extras = scaler.extras(sigma_n, x_test0, x0)
    y = model.apply(
        {"params": params},
        embedding,
        scaler.lambdas(axis),
        index,
        extras,
        method=PerformanceEstimator.head_on_grid,
    )
    return normaliser.denormalise(y)


def init_params(model: PerformanceEstimator, key, n_samples: int, order: int) -> dict:
    """Fresh weights for ẑ of ``n_samples`` recorded samples (the design's T) of a plant of ``order``."""
    z = jnp.zeros((1, n_samples, order + 1))
    return model.init(key, z, jnp.zeros((1, order + 1)), jnp.zeros((1, 2 * order + 1)))["params"]


def load_estimator(plant: str | Plant, path: str | Path | None = None) -> Estimator:
    """docs/method.md §5.3: the estimator saved at ``path``, or the pretrained one shipped for ``plant``.

    Raises:
      ValueError: unknown plant, no shipped weights for it, a missing/corrupt directory, a
        record of another format (:data:`FORMAT_VERSION`), an estimator of another family, or
        one made with another experiment design than the plant's (naming the fields that differ).
    """
    plant = get_plant(plant)
    name = plant.name
    if path is None:
        path = resources.files("esojax") / "pretrained" / name
        if not (path / "estimator.json").is_file():
            raise ValueError(f"no pretrained estimator ships for plant {name!r}")
    return read_estimator(path, of=plant)


def attach_calibration(path: str | Path, calibration: Calibration) -> None:
    """Give the estimator saved at ``path`` ``calibration`` (docs/method.md §8), leaving its weights
    and every other field as they are (its predictions stay bit for bit): ``calibration.npz``
    first, then ``estimator.json`` with its record, each replaced atomically.

    Raises:
      ValueError: no whole estimator record at ``path``, or one of another format
        (:data:`FORMAT_VERSION`); nothing is written then.
    """
    path = Path(path)
    meta = _read_record(path)
    calibration.save(path)
    meta["calibration"] = calibration.record()
    atomic_write(path / "estimator.json", lambda f: f.write(json.dumps(meta, indent=2).encode()))


def read_estimator(path: str | Path, of: Plant | None = None) -> Estimator:
    """The estimator saved at ``path``; with ``of``, it must be that family's, of its design.

    Raises:
      ValueError: a missing, incomplete or corrupt directory, a record of another format than
        :data:`FORMAT_VERSION` (or of none: an older esojax's), or (with ``of``) an estimator of
        another family, design or order.
    """
    path = Path(str(path))
    meta = _read_record(path)
    design = Design.from_dict(meta["design"])
    scaler = InputScaler.from_dict(meta["scaler"])
    if of is not None:
        _require_family(path, meta["plant"], design, scaler.order, of)
    params = _read_params(path, build_model(meta["model"]), design, scaler.order)
    return Estimator(
        meta["plant"],
        meta["model"],
        scaler,
        params,
        CriteriaNormaliser.from_dict(meta["criteria_normaliser"]),
        design,
        meta["info"],
        float(meta.get("smooth", 0.0)),  # written where not 0
        Calibration.read(path, meta["calibration"]) if "calibration" in meta else None,
    )


#: The fields every ``estimator.json`` holds; ``smooth`` (where not 0) and ``calibration`` may join them.
_FIELDS = ("format", "plant", "model", "scaler", "criteria_normaliser", "design", "info")


def _require_format(file: Path, meta) -> None:
    remedy = "use the esojax that wrote it, or train it again with this one (esojax train or esojax fit)"
    require_format(file, meta, "an estimator record", FORMAT_VERSION, remedy)


def _read_record(path: Path) -> dict:
    """``path/estimator.json``, of this format and whole."""
    file = path / "estimator.json"
    try:
        meta = json.loads(file.read_text())
    except FileNotFoundError:
        raise ValueError(f"estimator directory {path} is incomplete: {file} is missing") from None
    except NotADirectoryError:
        raise ValueError(f"estimator path {path} is not a directory") from None
    except ValueError:
        raise ValueError(f"{file} is not valid JSON") from None
    if not isinstance(meta, dict) or not {"plant", "model", "scaler"} <= set(meta):
        raise ValueError(f"{file} is not an esojax estimator record")
    _require_format(file, meta)
    missing = [k for k in _FIELDS if k not in meta]
    if missing:
        raise ValueError(f"{file} is not a whole estimator record: it lacks {', '.join(missing)}")
    return meta


def _require_family(path: Path, plant: str, design: Design, order: int, of: Plant) -> None:
    """The estimator at ``path`` (of ``plant``, ``design`` and ``order``) must be ``of``'s."""
    if plant != of.name:
        raise ValueError(f"estimator at {path} is for plant {plant!r}, not {of.name!r}")
    of.design.require_same(design, f"the estimator at {path}", f"plant {of.name!r}")
    if order != of.order:
        raise ValueError(
            f"the estimator at {path} reads ẑ of {order + 1} channels; plant "
            f"{of.name!r} is of order {of.order} ({of.n_lambdas})"
        )


def _read_params(path: Path, model: PerformanceEstimator, design: Design, order: int) -> dict:
    """``path/params.msgpack``, checked to be ``model``'s weights for ẑ of ``design`` and ``order``."""
    file = path / "params.msgpack"
    try:
        blob = file.read_bytes()
    except FileNotFoundError:
        raise ValueError(f"estimator directory {path} is incomplete: {file} is missing") from None
    # Shapes only: tracing init is cheap, running it (and compiling it) would not be.
    template = jax.eval_shape(lambda: init_params(model, jax.random.key(0), design.n_samples, order))
    try:
        params = serialization.msgpack_restore(blob)
    except Exception as exc:  # msgpack raises several types for a truncated/corrupt file
        raise ValueError(f"{file} is corrupt or truncated: {exc}") from None
    shapes = jax.tree.map(lambda a: tuple(a.shape), template)
    try:
        same = jax.tree.map(lambda a: tuple(np.shape(a)), params) == shapes
    except Exception:
        same = False
    if not same:
        raise ValueError(f"{file} does not match the model in estimator.json")
    return jax.tree.map(jnp.asarray, params)
