"""Datasets of simulated closed loops: basic experiment -> final one's criteria (docs/method.md §3.1, §5.2).

Sample ``i`` of a split is a pure function of ``(seed, split, i)``: plant parameters,
σn, ``x_test0``, ``x0`` and Λ drawn uniformly from the plant's ranges (Λ from its design's
``lambda_bounds``), the basic experiment (every λ = -basic_omega0, from ``x_test0``, its own
noise) -> ``ẑ (T, n + 1)``, and the final experiment (Λ from ``x0``, its own noise) -> the four
criteria. At the paper's design ω0 = 25, T = 1000 and (order n = 2) ẑ has 3 channels; x_test0
and x0 are ``(n,)``, Λ ``(n + 1,)``. A sample whose
basic or final experiment diverges is redrawn from ``(seed, split, i, attempt + 1)``
and counted, so the first m samples of a split of size n > m equal a split of size m,
whatever the shard size, chunk size or device count. With ``keep_diverged`` only a diverged
basic experiment redraws the sample: a final loop that diverged keeps its criteria, ``inf``,
which a target clips to the normaliser's top, so the estimator learns that those Λ fail
instead of only ever seeing the loops that survived (docs/method.md §3.1).

A split made with ``group = K > 1`` holds K final experiments per basic experiment: sample
``i`` draws K Λ, ``lambdas (K, n + 1)`` and ``criteria (K, 4)``, the K loops sharing one
noise realisation (common random numbers, as :func:`esojax.ideal_tune` uses), so the
differences within a group are the effect of Λ alone. That is what tuning ranks, and
what a train step can learn from while encoding ẑ once for K labels.

On disk, ``PATH/<split>/`` holds one ``.npy`` per array (float32, memory-mappable) and
``manifest.json`` (config, counts, per-file checksums, package versions, the experiment design
and, for a train split, the criteria normaliser estimators trained on it use), written last.
While a split is generated its shards live in ``PATH/<split>/shards/``: each is written
to a temporary file and renamed, with a sidecar JSON holding its checksum, so a rerun
after an interruption (SIGKILL included) redoes only the missing or corrupt shards and
ends with the same bytes.
"""

from __future__ import annotations

import functools
import json
import os
from collections.abc import Iterator, Mapping
from importlib import metadata
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from esojax.criteria import N_CRITERIA
from esojax.design import Design
from esojax.io import atomic_write, require_format, sha256, write_json
from esojax.jobs import Interrupted, require_writable_dir
from esojax.normalisation import CriteriaNormaliser
from esojax.observer import bandwidth
from esojax.plants import Plant, get_plant
from esojax.simulation import run_batches

__all__ = [
    "ARRAYS",
    "DatasetError",
    "FORMAT_VERSION",
    "SPLITS",
    "batch_rows",
    "batches",
    "concatenate",
    "criteria_normaliser",
    "draw_inputs",
    "generate",
    "generate_shard",
    "load",
    "log_cell_mass",
    "manifest",
    "precision",
    "simulate_samples",
    "write_concatenated",
]

SPLITS = {"train": 0, "validation": 1, "test": 2}
#: The paper's split sizes (docs/method.md §3.1).
PAPER_SIZES = {"train": 80_000, "validation": 20_000, "test": 12_000}
MAX_ATTEMPTS = 32
#: The layout of a split's ``manifest.json`` (and of its shards' ``config.json``) this esojax
#: writes and reads, recorded as ``config["format"]``. A split of any other format is refused:
#: generated again, it holds the same arrays. 2: the manifest always records the design and, for
#: a train split, the criteria normaliser.
FORMAT_VERSION = 2
ARRAYS = ("z_hat_test", "lambdas", "sigma_n", "x_test0", "x0", "params", "criteria")


class DatasetError(ValueError):
    """A dataset directory that cannot be used as asked: missing, corrupt or another config's."""


# --------------------------------------------------------------------------- sampling


def _sample_key(seed, split_id, index, attempt) -> jax.Array:
    key = jax.random.fold_in(jax.random.key(seed), split_id)
    return jax.random.fold_in(jax.random.fold_in(key, index), attempt)


def draw_inputs(
    plant: Plant,
    seed: int,
    split: str,
    indices,
    attempts,
    group: int = 1,
    grid_share: float = 0.0,
    log_share: float = 0.0,
    grid_log: bool = False,
) -> dict[str, np.ndarray]:
    """The inputs of samples ``indices (m,)`` at ``attempts (m,)``: a pure function of both.

    ``grid_share = p > 0``: each final experiment's Λ is, with probability p, one of the design's
    distinct tuning-grid candidates instead, uniformly (1 540 at the paper's design, 210 at order
    1), so the estimator sees the points tuning asks it about as often as tuning weighs them, the
    grid's corners included, which a uniform draw over the λ box all but misses. ``p = 0`` draws
    exactly what it always did.

    ``log_share = q > 0``: each final Λ drawn off the grid is, with probability q, drawn with
    every |λi| log-uniform over the design's bounds instead of uniform (docs/method.md §3.1).
    A uniform draw puts an eigenvalue slower than 5 (of [-80, -1]) in 5 % of draws, all three
    in 0.013 % (log-uniform: 37 % and 5 %); there the criteria change fastest and the optimum
    of an effort-weighted J often lies. ``q = 0`` draws exactly what it always did.

    ``grid_log``: the grid draw weights each candidate by the log-uniform mass of its cells
    instead (each λi drawn on the grid's axis with the log-uniform measure of the values
    nearest it, then sorted): the slowest corner, all three at the bound nearest zero, comes
    1.7 % of the grid draws at the paper's design instead of 0.065 %. Off: what it always did.

    Returns float32 ``params (m, P)``, ``sigma_n (m,)``, ``x_test0 (m, n)``, ``x0 (m, n)``,
    ``lambdas (m, n + 1)`` (``(m, group, n + 1)`` when ``group > 1``) and uint32 noise keys
    ``key_basic``, ``key_final (m, 2)``.
    """
    drawn = _draw_inputs(
        plant,
        group,
        float(grid_share),
        float(log_share),
        bool(grid_log),
        seed,
        SPLITS[split],
        jnp.asarray(indices, jnp.uint32),
        jnp.asarray(attempts, jnp.uint32),
    )
    return jax.tree.map(np.asarray, drawn)


def log_cell_mass(axis: np.ndarray) -> np.ndarray:
    """``(m,)``: the share of a log-uniform |λ| over ``[axis[0], axis[-1]]`` (``axis`` ascending,
    every value < 0) whose nearest value of ``axis`` is each one; the weights of ``grid_log``."""
    edges = np.concatenate([axis[:1], (axis[1:] + axis[:-1]) / 2, axis[-1:]])
    mass = -np.diff(np.log(-edges))
    return mass / mass.sum()


@functools.partial(jax.jit, static_argnums=(0, 1, 2, 3, 4))
def _draw_inputs(
    plant: Plant,
    group: int,
    grid_share: float,
    log_share: float,
    grid_log: bool,
    seed,
    split_id,
    indices,
    attempts,
):
    lambda_shape = (plant.n_lambdas,) if group == 1 else (group, plant.n_lambdas)
    lo, hi = (jnp.asarray(b, jnp.float32) for b in plant.param_bounds())

    def on_grid(key, lambdas):
        axis, index = plant.design.grid(plant.n_lambdas)
        cands = jnp.asarray(axis[index], jnp.float32)
        # A stream of its own (folded off the Λ key): the uniform draws stay what they were.
        pick, which = jax.random.split(jax.random.fold_in(key, 1))
        if grid_log:
            # Its own stream too; each axis value weighted by the log-uniform mass of the λ
            # nearest it, the three sorted as the candidates are (ascending).
            values = jnp.asarray(axis, jnp.float32)
            picks = jax.random.categorical(
                jax.random.fold_in(key, 3), jnp.log(log_cell_mass(axis)), shape=lambda_shape
            )
            snapped = jnp.sort(values[picks], axis=-1)
        else:
            snapped = cands[jax.random.randint(which, lambda_shape[:-1], 0, len(cands))]
        chosen = jax.random.bernoulli(pick, grid_share, lambda_shape[:-1])
        return jnp.where(chosen[..., None], snapped, lambdas)

    def log_uniform(key, lambdas):
        # Streams of their own (folded off the Λ key): the uniform and grid draws stay what they were.
        pick, which = jax.random.split(jax.random.fold_in(key, 2))
        fast, slow = (jnp.log(-jnp.float32(b)) for b in plant.design.lambda_bounds)
        drawn = -jnp.exp(jax.random.uniform(which, lambda_shape, jnp.float32, slow, fast))
        chosen = jax.random.bernoulli(pick, log_share, lambda_shape[:-1])
        low, high = plant.design.lambda_bounds  # exp(log) may round a hair outside them
        return jnp.where(chosen[..., None], jnp.clip(drawn, low, high), lambdas)

    def one(index, attempt):
        keys = jax.random.split(_sample_key(seed, split_id, index, attempt), 7)
        uniform = lambda k, shape, bounds: jax.random.uniform(  # noqa: E731
            k, shape, jnp.float32, bounds[0], bounds[1]
        )
        lambdas = uniform(keys[4], lambda_shape, plant.design.lambda_bounds)
        lambdas = log_uniform(keys[4], lambdas) if log_share else lambdas
        return {
            "params": jax.random.uniform(keys[0], lo.shape, jnp.float32, lo, hi),
            "sigma_n": uniform(keys[1], (), plant.sigma_n_range),
            "x_test0": uniform(keys[2], (plant.order,), plant.x0_range),
            "x0": uniform(keys[3], (plant.order,), plant.x0_range),
            "lambdas": on_grid(keys[4], lambdas) if grid_share else lambdas,
            "key_basic": jax.random.key_data(keys[5]),
            "key_final": jax.random.key_data(keys[6]),
        }

    return jax.vmap(one)(indices, attempts)


def simulate_samples(
    plant: Plant,
    inputs: Mapping[str, np.ndarray],
    n_steps: int,
    chunk_size: int,
    min_size: int = 1,
    keep_diverged: bool = False,
):
    """Basic and final experiment(s) of each sample -> ``(z_hat_test, criteria, diverged)``.

    ``criteria`` is ``(m, 4)``, or ``(m, K, 4)`` for grouped ``lambdas (m, K, n + 1)``, ``inf``
    for a final loop that diverged; a sample diverged if its basic or any of its final
    experiments did (its basic one only, with ``keep_diverged``).
    """
    m = len(inputs["sigma_n"])
    grouped = inputs["lambdas"].ndim == 3
    group = inputs["lambdas"].shape[1] if grouped else 1
    design = plant.design
    n_lambdas = plant.n_lambdas
    lambdas_basic = np.broadcast_to(
        np.asarray(bandwidth(design.basic_omega0, plant.order), np.float32), (m, n_lambdas)
    )
    final = lambda a: np.repeat(a, group, axis=0)  # noqa: E731  (sample-major, K loops each)
    common = {"params": inputs["params"], "sigma_n": inputs["sigma_n"], "k": np.full(m, design.k, np.float32)}
    both = {name: np.concatenate([a, final(a)]) for name, a in common.items()} | {
        "lambdas": np.concatenate([lambdas_basic, inputs["lambdas"].reshape(m * group, n_lambdas)]),
        "x0": np.concatenate([inputs["x_test0"], final(inputs["x0"])]),
    }
    keys = np.concatenate([inputs["key_basic"], final(inputs["key_final"])])
    criteria, z_hat, diverged, _ = run_batches(plant, both, keys, n_steps, chunk_size, min_size=min_size)
    criteria, diverged_final = criteria[m:], diverged[m:].reshape(m, group).any(axis=1)
    if grouped:
        criteria = criteria.reshape(m, group, N_CRITERIA)
    return z_hat[:m], criteria, diverged[:m] if keep_diverged else diverged[:m] | diverged_final


def generate_shard(
    plant: Plant,
    seed: int,
    split: str,
    start: int,
    stop: int,
    *,
    n_steps: int | None = None,
    chunk_size: int = 16_384,
    min_loops: int = 1,
    group: int = 1,
    grid_share: float = 0.0,
    log_share: float = 0.0,
    keep_diverged: bool = False,
    grid_log: bool = False,
) -> tuple[dict[str, np.ndarray], int]:
    """Samples ``[start, stop)`` of a split, redrawing diverged ones; -> (arrays, redraws).
    With ``keep_diverged``, a sample whose final loop diverged is kept, its criteria ``inf``.

    The first pass simulates at least ``min_loops`` loops (padding), so every shard of a
    split, the shorter last one included, runs at one compiled size.
    """
    n_steps = plant.design.n_steps if n_steps is None else n_steps
    indices = np.arange(start, stop)
    attempts = np.zeros(len(indices), np.int64)
    out: dict[str, np.ndarray] = {}
    pending = np.arange(len(indices))
    redraws = 0
    while len(pending):
        if attempts[pending].max() >= MAX_ATTEMPTS:
            raise DatasetError(
                f"plant {plant.name!r}: samples {indices[pending][:5].tolist()} diverged {MAX_ATTEMPTS} "
                f"draws in a row (|x| > {plant.design.divergence_bound:g}): check g_hat against g "
                "(g / g_hat must stay in (0, 3)) and the family's ranges"
            )
        inputs = draw_inputs(
            plant, seed, split, indices[pending], attempts[pending], group, grid_share, log_share, grid_log
        )
        min_size = min_loops if len(pending) == len(indices) else 1
        z_hat, criteria, diverged = simulate_samples(
            plant, inputs, n_steps, chunk_size, min_size, keep_diverged
        )
        values = {
            "z_hat_test": z_hat,
            "lambdas": inputs["lambdas"],
            "sigma_n": inputs["sigma_n"],
            "x_test0": inputs["x_test0"],
            "x0": inputs["x0"],
            "params": inputs["params"],
            "criteria": criteria,
        }
        for name, value in values.items():
            if name not in out:
                out[name] = np.empty((len(indices),) + value.shape[1:], np.float32)
            out[name][pending[~diverged]] = value[~diverged]
        redraws += int(diverged.sum())
        attempts[pending[diverged]] += 1
        pending = pending[diverged]
    return out, redraws


# --------------------------------------------------------------------------- storage


def _shard_dtype(plant: Plant, n_steps: int, group: int) -> np.dtype:
    per_final = () if group == 1 else (group,)
    return np.dtype(
        [
            ("z_hat_test", np.float32, (n_steps // plant.design.decimation, plant.n_lambdas)),
            ("lambdas", np.float32, per_final + (plant.n_lambdas,)),
            ("sigma_n", np.float32),
            ("x_test0", np.float32, (plant.order,)),
            ("x0", np.float32, (plant.order,)),
            ("params", np.float32, (plant.n_params,)),
            ("criteria", np.float32, per_final + (N_CRITERIA,)),
        ]
    )


def _versions() -> dict[str, str]:
    names = ("esojax", "jax", "jaxlib", "numpy")
    return {name: metadata.version(name) for name in names}


def dataset_config(
    plant: Plant,
    split: str,
    n: int,
    seed: int,
    n_steps: int,
    shard_size: int,
    group: int = 1,
    grid_share: float = 0.0,
    log_share: float = 0.0,
    keep_diverged: bool = False,
    grid_log: bool = False,
) -> dict:
    """What determines a split's bytes; two runs with equal configs write equal files."""
    config = {
        "format": FORMAT_VERSION,
        "plant": plant.name,
        "split": split,
        "n": n,
        "seed": seed,
        "n_steps": n_steps,
        "shard_size": shard_size,
        "param_names": list(plant.param_names),
    }
    # Absent where they have their first values (ungrouped, order 2, off the grid, float32, no
    # limits, the paper's design): format 2's layout lists what differs. A split resumed or made
    # again is compared with the config it was made with (_check_out_dir): listing them would
    # take a new format, and every format-2 split made so far would be refused.
    config |= {"group": group} if group > 1 else {}
    config |= {"order": plant.order} if plant.order != 2 else {}
    config |= {"grid_share": grid_share} if grid_share else {}
    config |= {"log_share": log_share} if log_share else {}
    config |= {"grid_log": True} if grid_log else {}
    config |= {"keep_diverged": True} if keep_diverged else {}
    config |= {"precision": "float64"} if precision() == "float64" else {}
    # The actuator limits change every loop's bytes (docs/method.md §1.9): a split resumed under
    # other limits is refused by name.
    config |= {"u_limits": list(plant.u_limits)} if plant.u_limits is not None else {}
    config |= {"du_max": plant.du_max} if plant.du_max is not None else {}
    return config | ({"design": plant.design.to_dict()} if plant.design != Design() else {})


def precision() -> str:
    """What this process simulates in: ``"float64"`` with ``jax_enable_x64``, else ``"float32"``.

    Recorded with every split (stored arrays are float32 either way): the noise draws, and so
    the bytes, differ between the two (docs/method.md §1.6).
    """
    return "float64" if jax.config.jax_enable_x64 else "float32"


def _check_out_dir(out: Path, config: dict) -> None:
    """``out`` must be a directory this process can write (or make), holding nothing but this
    config's data."""
    if out.exists() and not out.is_dir():
        raise DatasetError(f"out={out} is a file, not a directory")
    try:
        require_writable_dir(out)
    except ValueError as exc:
        raise DatasetError(str(exc)) from None
    for manifest_path in sorted(out.glob("*/manifest.json")) + sorted(out.glob("*/shards/config.json")):
        try:
            other = json.loads(manifest_path.read_text())
            other = other.get("config", other)
        except (OSError, ValueError):
            raise DatasetError(f"{manifest_path} is unreadable: remove it or use another out") from None
        owner = manifest_path.parent if manifest_path.name == "manifest.json" else manifest_path.parent.parent
        _require_format(manifest_path, other, f"remove {owner} (generated again, it holds the same arrays)")
        same_split = owner.name == config["split"]
        if other.get("plant") != config["plant"] or other.get("seed") != config["seed"]:
            raise DatasetError(
                f"out={out} holds {other.get('plant')!r} data with seed {other.get('seed')} "
                f"({owner.name}); this run is {config['plant']!r} with seed {config['seed']}"
            )
        made_in, now = other.get("precision", "float32"), config.get("precision", "float32")
        if same_split and made_in != now:
            raise DatasetError(
                f"split {config['split']!r} at {out} was made in {made_in}; this process simulates in {now} "
                f"(jax_enable_x64 is {'on' if now == 'float64' else 'off'}): finish it in {made_in}, "
                f"or use another out"
            )
        if same_split and other != config:
            changed = sorted(k for k in set(config) | set(other) if other.get(k) != config.get(k))
            raise DatasetError(
                f"out={out} already holds split {config['split']!r} made with a different "
                f"{', '.join(changed)}: use another out or remove {out / config['split']}"
            )


def _shard_ranges(n: int, shard_size: int) -> list[tuple[int, int]]:
    return [(a, min(a + shard_size, n)) for a in range(0, n, shard_size)]


def _shard_done(shard_dir: Path, index: int) -> bool:
    data, meta = shard_dir / f"{index:05d}.npy", shard_dir / f"{index:05d}.json"
    if not (data.exists() and meta.exists()):
        return False
    try:
        recorded = json.loads(meta.read_text())["sha256"]
    except (OSError, ValueError, KeyError):
        return False
    return sha256(data) == recorded


def generate(
    plant: str | Plant,
    split: str,
    n: int,
    seed: int,
    out: str | os.PathLike,
    *,
    n_steps: int | None = None,
    shard_size: int = 4096,
    chunk_size: int = 16_384,
    shard_range: tuple[int, int] | None = None,
    group: int = 1,
    grid_share: float = 0.0,
    log_share: float = 0.0,
    keep_diverged: bool = False,
    grid_log: bool = False,
    progress: bool = True,
) -> dict:
    """Generate (or finish) split ``split`` of ``n`` samples under ``out``; return its manifest.

    ``group = K > 1`` gives each sample K final experiments (see the module docstring).
    ``grid_share = p`` draws each final Λ from the design's tuning grid with probability p
    (:func:`draw_inputs`; docs/method.md §3.1); ``log_share = q`` draws each other final Λ
    log-uniform in |λ| with probability q; ``grid_log`` weights the grid draw log-uniformly.
    ``keep_diverged`` keeps a sample whose final loop
    diverged, its criteria ``inf`` (the module docstring), and counts those loops.

    ``shard_range = (a, b)`` generates only shards ``a <= s < b`` (one job of a sweep); the
    split is assembled by whichever run finds every shard present.

    Raises:
      ValueError / DatasetError: unknown plant or split, ``n <= 0``, ``group < 1``, or an
        ``out`` that is a file or holds another config's data; nothing is written then.
    """
    plant = get_plant(plant)
    n_steps = plant.design.n_steps if n_steps is None else n_steps
    _check_generate_args(
        plant,
        split,
        n,
        n_steps,
        shard_size,
        chunk_size,
        shard_range,
        group,
        grid_share,
        log_share,
        keep_diverged,
        grid_log,
    )
    out = Path(out)
    config = dataset_config(
        plant,
        split,
        int(n),
        int(seed),
        n_steps,
        shard_size,
        int(group),
        float(grid_share),
        float(log_share),
        keep_diverged,
        grid_log,
    )
    _check_out_dir(out, config)
    split_dir = out / split
    if (split_dir / "manifest.json").exists():
        return json.loads((split_dir / "manifest.json").read_text())
    shard_dir = split_dir / "shards"
    ranges = _shard_ranges(n, shard_size)
    first, last = shard_range or (0, len(ranges))
    todo = [i for i in range(max(first, 0), min(last, len(ranges))) if not _shard_done(shard_dir, i)]
    shard_dir.mkdir(parents=True, exist_ok=True)
    if not (shard_dir / "config.json").exists():
        write_json(shard_dir / "config.json", config)
    total = sum(b - a for a, b in (ranges[i] for i in todo))
    bar = _progress(total=total, enabled=progress, label=f"generate {split}")
    made = 0
    try:
        dtype = _shard_dtype(plant, n_steps, group)
        for i in todo:
            a, b = ranges[i]
            _write_shard(shard_dir, i, (a, b), plant, config, dtype, chunk_size)
            bar.update(b - a)
            made += 1
    except KeyboardInterrupt:  # each shard is written atomically: the finished ones are whole
        bar.close()
        k, done = made, len(ranges) - len(todo) + made
        raise Interrupted(
            f"generating split {split!r} (shard {k + 1} of the {len(todo)} to make)",
            f"{done} of its {len(ranges)} shards are done and kept in {shard_dir}",
        ) from None
    bar.close()
    if all(_shard_done(shard_dir, i) for i in range(len(ranges))):
        try:
            return _assemble(split_dir, config, len(ranges), plant)
        except KeyboardInterrupt:
            raise Interrupted(
                f"assembling split {split!r}", f"its {len(ranges)} shards are kept in {shard_dir}"
            ) from None
    return {"config": config, "complete": False}


def _check_generate_args(
    plant,
    split,
    n,
    n_steps,
    shard_size,
    chunk_size,
    shard_range,
    group,
    grid_share,
    log_share,
    keep_diverged,
    grid_log=False,
):
    """:func:`generate`'s arguments, each bad one named before anything is written."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {sorted(SPLITS)}, got {split!r}")
    if not isinstance(n, (int, np.integer)) or n <= 0:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    if not isinstance(group, (int, np.integer)) or group < 1:
        raise ValueError(f"group must be a positive integer, got {group!r}")
    for name, share in (("grid_share", grid_share), ("log_share", log_share)):
        if not (isinstance(share, (int, float)) and 0.0 <= share <= 1.0):
            raise ValueError(f"{name} must be a share in [0, 1], got {share!r}")
    for name, flag in (("keep_diverged", keep_diverged), ("grid_log", grid_log)):
        if not isinstance(flag, bool):
            raise ValueError(f"{name} must be true or false, got {flag!r}")
    m = plant.design.decimation
    if not isinstance(shard_size, (int, np.integer)) or shard_size < 1:
        raise ValueError(f"shard_size must be a positive integer (samples per shard), got {shard_size!r}")
    if not isinstance(n_steps, (int, np.integer)) or n_steps <= 0 or n_steps % m:
        raise ValueError(
            f"n_steps must be a positive multiple of {m} (the design's record decimation), got {n_steps!r}"
        )
    if not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise ValueError(
            f"chunk_size must be a positive integer (loops simulated at once), got {chunk_size!r}"
        )
    n_shards = -(-int(n) // shard_size)
    if shard_range is not None:
        if len(shard_range) != 2 or not all(isinstance(i, (int, np.integer)) for i in shard_range):
            raise ValueError(f"shard_range must be two shard indices [first, stop), got {list(shard_range)}")
        if not 0 <= shard_range[0] < shard_range[1] <= n_shards:
            raise ValueError(
                f"shard_range [first, stop) must satisfy 0 <= first < stop <= {n_shards} "
                f"(the split has {n_shards} shards of {shard_size}), got {list(shard_range)}"
            )


def _write_shard(shard_dir: Path, i: int, rows, plant: Plant, config: dict, dtype, chunk_size: int):
    """Shard ``i`` (samples ``a <= s < b`` of ``rows``) of the split ``config`` describes, simulated
    and written atomically, then its record (checksum, redraws, count): a shard with a record is
    done."""
    a, b = rows
    group = config.get("group", 1)
    arrays, redraws = generate_shard(
        plant,
        config["seed"],
        config["split"],
        a,
        b,
        n_steps=config["n_steps"],
        chunk_size=chunk_size,
        min_loops=(1 + group) * config["shard_size"],
        group=group,
        grid_share=float(config.get("grid_share", 0.0)),
        log_share=float(config.get("log_share", 0.0)),
        keep_diverged=bool(config.get("keep_diverged", False)),
        grid_log=bool(config.get("grid_log", False)),
    )
    records = np.empty(b - a, dtype)
    for name in ARRAYS:
        records[name] = arrays[name]
    data_path = shard_dir / f"{i:05d}.npy"
    atomic_write(data_path, lambda f, r=records: np.save(f, r, allow_pickle=False))
    record = {"sha256": sha256(data_path), "redraws": redraws, "count": b - a}
    if config.get("keep_diverged"):
        record["diverged_kept"] = int(np.sum(~np.isfinite(arrays["criteria"]).all(axis=-1)))
    write_json(shard_dir / f"{i:05d}.json", record)


def _progress(total: int, enabled: bool, label: str | None = None):
    from tqdm.auto import tqdm

    # disable=None: no bar where stderr is not a terminal; a log gets the summary line alone.
    return tqdm(
        total=total, desc=label, unit="sample", disable=None if enabled and total else True, smoothing=0.1
    )


def _assemble(split_dir: Path, config: dict, n_shards: int, plant: Plant) -> dict:
    """Shards -> one memory-mappable ``.npy`` per array, then the manifest, then no shards."""
    shard_dir = split_dir / "shards"
    n = config["n"]
    metas = [json.loads((shard_dir / f"{i:05d}.json").read_text()) for i in range(n_shards)]
    shards = [np.load(shard_dir / f"{i:05d}.npy", mmap_mode="r") for i in range(n_shards)]
    files = {
        name: write_concatenated(split_dir / f"{name}.npy", [s[name] for s in shards]) for name in ARRAYS
    }
    manifest = {
        "config": config,
        "complete": True,
        "count": n,
        "diverged_redrawn": sum(m["redraws"] for m in metas),
        **({"diverged_kept": sum(m["diverged_kept"] for m in metas)} if config.get("keep_diverged") else {}),
        "files": files,
        "shards": [
            {
                "range": [i * config["shard_size"], min((i + 1) * config["shard_size"], n)],
                "sha256": m["sha256"],
                "redraws": m["redraws"],
            }
            for i, m in enumerate(metas)
        ],
        "versions": _versions(),
        "design": plant.design.to_dict(),
        "precision": config.get("precision", "float32"),
    }
    if config["split"] == "train":
        normaliser = plant.criteria_normaliser or CriteriaNormaliser.fit(
            np.load(split_dir / "criteria.npy", mmap_mode="r")
        )
        manifest["criteria_normaliser"] = normaliser.to_dict()
    write_json(split_dir / "manifest.json", manifest)
    for path in shard_dir.iterdir():
        path.unlink()
    shard_dir.rmdir()
    return manifest


def concatenate(sources, out: str | os.PathLike, split: str = "train") -> dict:
    """Split ``split`` of the datasets at ``sources``, rows in that order, as split ``split`` at
    ``out``: more data for a family than one generation made. Returns its manifest.

    The sources must be splits of one family, design, horizon, group, grid share and precision
    (their log shares may differ: the union's is the row-weighted mean; so may ``keep_diverged``:
    the union keeps diverged loops where any source did, and lists each source's),
    each of its own seed (sample ``i`` is a function of ``(seed, split, i)``: two splits of one
    seed share their rows). Each array is written atomically, the manifest last, recording the
    sources (path, seed, count); its ``config`` is the first source's with the total count. A
    train split keeps the sources' criteria normaliser where they share one (a family's fixed
    normaliser) and is given one fitted on the union otherwise, as :func:`generate` does.

    Raises:
      DatasetError: fewer than two sources, a missing or incomplete source split, sources
        that differ in anything but seed, count, log share and keep_diverged (naming the fields),
        a repeated seed, or ``out`` already holding split ``split`` (one stopped before its
        manifest is redone).
    """
    paths = [Path(path) for path in sources]
    if len(paths) < 2:
        raise DatasetError(f"concatenate needs at least two source datasets, got {len(paths)}")
    records = [manifest(path, split) for path in paths]
    first = records[0]
    for path, record in zip(paths[1:], records[1:], strict=True):
        # The log share and keep_diverged may differ: the union is a mixture of its sources.
        mine, theirs = (
            {
                **r["config"],
                "n": None,
                "seed": None,
                "log_share": None,
                "keep_diverged": None,
                "design": r["design"],
                "precision": r.get("precision"),
            }
            for r in (record, first)
        )
        changed = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
        if changed:
            raise DatasetError(f"{path} differs from {paths[0]} in {', '.join(changed)}: cannot concatenate")
    seeds = [record["config"]["seed"] for record in records]
    if len(set(seeds)) < len(seeds):
        raise DatasetError(f"the sources repeat a seed ({seeds}): their rows would repeat")
    split_dir = Path(out) / split
    if (split_dir / "manifest.json").exists():  # one stopped before its manifest is redone
        raise DatasetError(f"{split_dir} holds a split already: use another out or remove it")
    split_dir.mkdir(parents=True, exist_ok=True)
    n = sum(record["count"] for record in records)
    arrays = [load(path, split) for path in paths]  # shapes checked against each manifest
    files = {
        name: write_concatenated(split_dir / f"{name}.npy", [a[name] for a in arrays]) for name in ARRAYS
    }
    offsets = np.cumsum([0] + [record["count"] for record in records])
    log_share = sum(r["config"].get("log_share", 0.0) * r["count"] for r in records) / n
    keep_diverged = any(r["config"].get("keep_diverged", False) for r in records)
    config = {k: v for k, v in first["config"].items() if k not in ("log_share", "keep_diverged")} | {"n": n}
    mixed = {"log_share": log_share} if log_share else {}
    mixed |= {"keep_diverged": True} if keep_diverged else {}
    result = {
        **{k: v for k, v in first.items() if k not in ("criteria_normaliser", "diverged_kept")},
        "config": config | mixed,
        "count": n,
        "files": files,
        "diverged_redrawn": sum(record["diverged_redrawn"] for record in records),
        **({"diverged_kept": sum(r.get("diverged_kept", 0) for r in records)} if keep_diverged else {}),
        "shards": [
            {**shard, "range": [shard["range"][0] + int(offset), shard["range"][1] + int(offset)]}
            for record, offset in zip(records, offsets[:-1], strict=True)
            for shard in record["shards"]
        ],
        "sources": [
            {"path": str(path.absolute()), "seed": record["config"]["seed"], "count": record["count"]}
            | {k: record["config"][k] for k in ("log_share", "keep_diverged") if k in record["config"]}
            for path, record in zip(paths, records, strict=True)
        ],
        "versions": _versions(),
    }
    if "criteria_normaliser" in first:
        shared = all(record["criteria_normaliser"] == first["criteria_normaliser"] for record in records)
        result["criteria_normaliser"] = (
            first["criteria_normaliser"]
            if shared
            else CriteriaNormaliser.fit(np.load(split_dir / "criteria.npy", mmap_mode="r")).to_dict()
        )
    write_json(split_dir / "manifest.json", result)
    return result


def write_concatenated(path: Path, parts: list[np.ndarray]) -> dict:
    """``parts`` (memory maps, ``(n_i, ...)``) written one after the other to ``path`` as one
    ``.npy`` (atomically, a block of rows at a time); its manifest entry."""
    shape = (sum(len(part) for part in parts),) + parts[0].shape[1:]

    def write(f):
        np.lib.format.write_array_header_1_0(f, {"descr": "<f4", "fortran_order": False, "shape": shape})
        for part in parts:
            for start in range(0, len(part), 8192):
                f.write(np.ascontiguousarray(part[start : start + 8192], "<f4").tobytes())

    atomic_write(path, write)
    return {"shape": list(shape), "sha256": sha256(path)}


# --------------------------------------------------------------------------- reading


def load(
    path: str | os.PathLike, split: str, *, verify: bool = False, plant: Plant | None = None
) -> dict[str, np.ndarray]:
    """Split ``split`` of the dataset at ``path`` as read-only memory-mapped arrays; with
    ``plant``, the split must be of that family and its design (the one check every reader of
    data for a family makes).

    Returns ``z_hat_test (n, 1000, 3)``, ``lambdas (n, 3)``, ``sigma_n (n,)``,
    ``x_test0 (n, 2)``, ``x0 (n, 2)``, ``params (n, P)``, ``criteria (n, 4)`` (IAE, IAC,
    IACD, IADEE) at the paper's design; a grouped split has ``lambdas (n, K, 3)`` and
    ``criteria (n, K, 4)``. A family of order 1 has ẑ ``(n, T, 2)``, Λ ``(…, 2)``, x ``(n, 1)``.
    Shapes are checked against the manifest (a truncated file fails); ``verify`` also checks
    every checksum.

    Raises:
      DatasetError: a missing, incomplete or corrupt split.
      ValueError: (with ``plant``) a split of another family or design, naming it.
    """
    split_dir = Path(path) / split
    record = manifest(path, split)
    files = record["files"]
    arrays = {}
    for name in ARRAYS:
        file = split_dir / f"{name}.npy"
        try:
            array = np.load(file, mmap_mode="r", allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise DatasetError(f"{file} is missing or truncated: {exc}") from None
        if list(array.shape) != files[name]["shape"]:
            raise DatasetError(f"{file} has shape {array.shape}, the manifest says {files[name]['shape']}")
        if verify and sha256(file) != files[name]["sha256"]:
            raise DatasetError(f"{file} fails its checksum: regenerate the split")
        arrays[name] = array
    if plant is not None:
        if record["config"]["plant"] != plant.name:
            raise ValueError(f"data at {path} is not for plant {plant.name!r}")
        plant.design.require_same(
            Design.from_dict(record["design"]), f"the {split} split at {path}", f"plant {plant.name!r}"
        )
    return arrays


def group_size(arrays: Mapping[str, np.ndarray]) -> int:
    """K, the final experiments per sample of loaded split ``arrays``: 1 when ungrouped."""
    criteria = arrays["criteria"]
    return int(criteria.shape[1]) if criteria.ndim == 3 else 1


def manifest(path: str | os.PathLike, split: str) -> dict:
    """``manifest.json`` of split ``split`` at ``path``, of :data:`FORMAT_VERSION`.

    Raises:
      DatasetError: no such split, a manifest that is not one, or one of another format.
    """
    split_dir = Path(path) / split
    manifest_path = split_dir / "manifest.json"
    if not manifest_path.exists():
        unfinished = (split_dir / "shards").exists()
        hint = " (its generation did not finish: rerun esojax generate)" if unfinished else ""
        raise DatasetError(f"no dataset split {split!r} at {path}{hint}")
    try:
        record = json.loads(manifest_path.read_text())
    except ValueError:
        record = None
    if not isinstance(record, dict) or not {"config", "files"} <= set(record):
        raise DatasetError(f"{manifest_path} is not a valid esojax manifest")
    _require_format(manifest_path, record["config"])
    return record


def design_of(path: str | os.PathLike, split: str) -> Design:
    """The experiment design split ``split`` at ``path`` was made with."""
    return Design.from_dict(manifest(path, split)["design"])


def criteria_normaliser(path: str | os.PathLike, plant: Plant | None = None) -> CriteriaNormaliser:
    """The normaliser recorded with the train split at ``path``; with ``plant``, a split of its family.

    Raises:
      ValueError: (with ``plant``) a split of another family.
    """
    m = manifest(path, "train")
    if plant is not None and m["config"]["plant"] != plant.name:
        raise ValueError(f"data at {path} is not for plant {plant.name!r}")
    return CriteriaNormaliser.from_dict(m["criteria_normaliser"])


def _require_format(path: Path, config, remedy: str = "") -> None:
    remedy = remedy or "generate it again with this esojax (the same arrays), or use the esojax that made it"
    require_format(path, config, "a dataset split", FORMAT_VERSION, remedy, error=DatasetError)


def batches(
    arrays: Mapping[str, np.ndarray], batch_size: int, seed: int, epoch: int, *, drop_last: bool = True
) -> Iterator[dict[str, np.ndarray]]:
    """Shuffled minibatches of a split, read from its memory maps one batch at a time.

    The order is a pure function of ``(seed, epoch)`` (:func:`batch_rows`); each batch is a
    fresh in-memory copy of ``batch_size`` rows (:func:`gather`), so the split itself is
    never copied.
    """
    for rows in batch_rows(len(arrays["sigma_n"]), batch_size, seed, epoch, drop_last=drop_last):
        yield gather(arrays, rows)


def batch_rows(
    n: int, batch_size: int, seed: int, epoch: int, *, drop_last: bool = True
) -> Iterator[np.ndarray]:
    """The row indices of each shuffled minibatch of a split of ``n`` rows, epoch ``epoch``."""
    order = np.random.default_rng([seed, epoch]).permutation(n)
    stop = n - n % batch_size if drop_last else n
    for a in range(0, stop, batch_size):
        yield order[a : a + batch_size]


def gather(arrays: Mapping[str, np.ndarray], rows: np.ndarray) -> dict[str, np.ndarray]:
    """``rows`` of every array, in their order, read in ascending order (memory-map locality)."""
    rows = np.asarray(rows)
    sorted_rows = np.sort(rows)
    undo = np.argsort(np.argsort(rows, kind="stable"), kind="stable")
    return {name: np.asarray(arr[sorted_rows])[undo] for name, arr in arrays.items()}
