"""Every number the tests pin, what it pins, and how far another CPU may move it.

On one machine esojax gives the same bits whatever the batch, chunk or device count (tests of
their own check that). Across CPUs the last bits of a float32 result move: XLA compiles for the
instruction set it finds (SSE4.2, AVX, AVX2, AVX-512: other vector widths, other FMA use), and
the matrix products block for the caches they find, so sums accumulate in another order.
Each tolerance below is the drift ``python -m benchmarks.isa_drift`` measured across XLA's
instruction sets (``XLA_FLAGS=--xla_cpu_max_isa=...``), times a margin for CPUs none of
them stands for; the figures are in docs/reproducibility.md. ``.ci/run`` runs
every test marked ``pinned`` a second time under ``--xla_cpu_max_isa=AVX2``.
"""

import hashlib
import os
import platform
import re
from pathlib import Path

import numpy as np

import esojax
from esojax import data

# --------------------------------------------------------------------------- shipped estimators

#: What each shipped estimator predicts (IAE, IAC, IACD, IADEE) for three candidates of a
#: mid-range system (:func:`shipped_predictions`): the weights, the input scaling and the
#: normaliser all as they shipped.
SHIPPED_PREDICTIONS = {
    "m1d": [
        [0.13174156844615936, 2.8382480144500732, 1309.9921875, 32.839542388916016],
        [0.20782260596752167, 2.06282114982605, 202.673828125, 7.873817443847656],
        [4.2449951171875, 1.4660214185714722, 0.9025065898895264, 11.25992202758789],
    ],
    "ns": [
        [0.07115912437438965, 40.12718200683594, 24953.451171875, 30.285818099975586],
        [0.0811813697218895, 8.918754577636719, 4094.230712890625, 4.700533390045166],
        [2.065897226333618, 5.679142475128174, 24.20149040222168, 6.151795387268066],
    ],
    "motor_speed": [
        [0.0653686374425888, 0.09951674938201904, 6.035272598266602, 1.303797721862793],
        [0.0683211088180542, 0.09505787491798401, 3.3535947799682617, 1.3235324621200562],
        [0.6372709274291992, 0.0912046879529953, 0.5335097908973694, 6.087874889373779],
    ],
    "universal1": [
        [0.02724919095635414, 0.6008446216583252, 270.4204406738281, 0.40699076652526855],
        [0.027952095493674278, 0.40826523303985596, 136.6088104248047, 0.23454676568508148],
        [0.019916512072086334, 0.1481100469827652, 0.9058762192726135, 0.07731933891773224],
    ],
    "universal2": [
        [0.06436458230018616, 39.709163665771484, 25792.076171875, 30.033071517944336],
        [0.06555524468421936, 8.234659194946289, 4065.54345703125, 4.384650230407715],
        [0.09950301051139832, 0.5490247011184692, 5.234319686889648, 0.22054137289524078],
    ],
}
#: Measured drift (worst of the three): 9.2e-7 under the default, AVX-512 and AVX2, 5.3e-6 under
#: AVX and SSE4.2, 2.3e-6 on an AVX2-only AMD EPYC. A changed weight or scaler moves them by far more.
SHIPPED_RTOL = 5e-5


def shipped_predictions(plant: str) -> np.ndarray:
    """``(3, 4)`` the shipped estimator's criteria for three candidates of a mid-range system."""
    from esojax.tuning import candidates

    family = esojax.get_plant(plant)
    params = {n: (lo + hi) / 2 for n, (lo, hi) in family.param_ranges.items()}
    n = family.order
    x_test0, x0 = [0.3, -0.2][:n], [0.1, 0.2][:n]
    basic = esojax.bandwidth(family.design.basic_omega0, n)
    z = esojax.simulate(plant, params, basic, x_test0, sigma_n=0.005).z_hat
    cands = candidates(None, family.design, family.n_lambdas)
    estimator = esojax.load_estimator(plant)
    pred = estimator.predict(z, cands[[0, min(500, len(cands) // 2), -1]], 0.005, x_test0, x0)
    return np.stack([pred[k] for k in esojax.CRITERIA], -1)


# --------------------------------------------------------------------------- dataset bytes

#: sha256 (first 16 hex digits) of every array of small train splits (:func:`split_digests`),
#: made before experiment designs existed: with the paper's design the bytes must not move.
#: Exact bits are the point here, so they are pinned per instruction-set class (:func:`isa_class`):
#: every set measured with FMA (AVX2, AVX-512) gives the first bits, every set without it (AVX,
#: SSE4.2) the second: a fused multiply-add rounds once where a multiply and an add round twice,
#: from the random draws' ``lo + (hi - lo) * u`` on.
SPLIT_DIGESTS = {
    "fma": {
        "m1d-g1": {
            "criteria.npy": "a0e185603a388dfe",
            "lambdas.npy": "82924c3e670ff44d",
            "params.npy": "9ba4275d1e1dc1f4",
            "sigma_n.npy": "f8402ee40b7c8aec",
            "x0.npy": "18919f5368b79037",
            "x_test0.npy": "ac7d95d8b4c295fe",
            "z_hat_test.npy": "058a5bfba811e3ef",
        },
        "m1d-g4": {
            "criteria.npy": "812e41054e706c8b",
            "lambdas.npy": "0b1d861a81fcf72f",
            "z_hat_test.npy": "058a5bfba811e3ef",
        },
        "ns-g1": {
            "criteria.npy": "0539e826e5b27ef8",
            "params.npy": "c1bf634378f7a02b",
            "z_hat_test.npy": "45fcea63495c1327",
        },
        "ns-g4": {
            "criteria.npy": "b68c7251a1e2ec18",
            "lambdas.npy": "0b1d861a81fcf72f",
            "z_hat_test.npy": "45fcea63495c1327",
        },
    },
    "no fma": {
        "m1d-g1": {
            "criteria.npy": "d3c637c202159f7e",
            "lambdas.npy": "f200037d84636bdd",
            "params.npy": "02dcfe53dbda4bd5",
            "sigma_n.npy": "f8402ee40b7c8aec",
            "x0.npy": "7292ce410edb9512",
            "x_test0.npy": "e60722d71928973f",
            "z_hat_test.npy": "c215582ac204cec8",
        },
        "m1d-g4": {
            "criteria.npy": "117796615e7f4b77",
            "lambdas.npy": "45018a668bc212b9",
            "z_hat_test.npy": "c215582ac204cec8",
        },
        "ns-g1": {
            "criteria.npy": "7d9f4208e183c747",
            "params.npy": "c1bf634378f7a02b",
            "z_hat_test.npy": "f3ba7f5258835a72",
        },
        "ns-g4": {
            "criteria.npy": "14482c5a9d669ae6",
            "lambdas.npy": "45018a668bc212b9",
            "z_hat_test.npy": "f3ba7f5258835a72",
        },
    },
}
#: ``--xla_cpu_max_isa`` values below FMA.
ISAS_WITHOUT_FMA = ("SSE4_2", "AVX")


def isa_class(xla_flags: str | None = None, cpuinfo: Path = Path("/proc/cpuinfo")) -> str | None:
    """``"fma"`` or ``"no fma"``: whether XLA compiles with fused multiply-adds in this process
    (the CPU has AVX2 and FMA, and ``XLA_FLAGS`` does not cap the set below them); ``None``
    off Linux on x86-64, where the digests were never measured, and where ``/proc/cpuinfo``
    lists no flags. ``xla_flags`` (default: ``$XLA_FLAGS``) and ``cpuinfo``: for its own test."""
    if platform.machine().lower() not in ("x86_64", "amd64") or not cpuinfo.is_file():
        return None
    # XLA reads the flag case-insensitively, and the last of several wins (as .ci/run appends
    # its cap to whatever XLA_FLAGS already holds).
    capped = re.findall(
        r"--xla_cpu_max_isa=(\w+)", os.environ.get("XLA_FLAGS", "") if xla_flags is None else xla_flags
    )
    if capped and capped[-1].upper() in ISAS_WITHOUT_FMA:
        return "no fma"
    line = re.search(r"^flags\s*:(.*)$", cpuinfo.read_text(errors="replace"), re.M)
    if line is None:  # no feature list (some virtual machines): the class cannot be told
        return None
    return "fma" if {"avx2", "fma"} <= set(line.group(1).split()) else "no fma"


#: The cases of :data:`SPLIT_DIGESTS`: ``"m1d-g4"`` is plant m1d in groups of 4.
SPLIT_CASES = sorted(SPLIT_DIGESTS["fma"])


def split_digests(case: str, out: Path) -> dict[str, str]:
    """Make ``case``'s split in ``out`` and digest the arrays :data:`SPLIT_DIGESTS` pins."""
    plant, group = case.split("-g")
    data.generate(plant, "train", 40, 3, out, n_steps=2000, shard_size=16, group=int(group), progress=False)
    return {
        name: hashlib.sha256((out / "train" / name).read_bytes()).hexdigest()[:16]
        for name in SPLIT_DIGESTS["fma"][case]
    }


# --------------------------------------------------------------------------- the simulator

#: The criteria-vs-ω0 case of docs/method.md §4.4 (M1D), and its criteria at ω0 = 25,
#: noise-free, from the float64 reference to the digits printed.
REFERENCE_CASE = dict(b1=-8.8255, b2=-20.169, b3=0.25, b4=0.25, b5=2.0, b6=1.0, b7=1.0)
REFERENCE_CASE_CRITERIA = [0.99122, 3.22508, 11.5467, 18.7682]
#: Measured: 8.4e-6 under every instruction set, the printed digits' own rounding (up to 5e-6)
#: and float32's error against the float64 reference; the instruction set moves neither digit.
REFERENCE_CASE_RTOL = 1e-4


def reference_case_criteria() -> np.ndarray:
    """``(4,)`` the reference case's criteria as esojax simulates them."""
    return esojax.simulate("m1d", REFERENCE_CASE, esojax.bandwidth(25.0, order=2), [1.0, 0.0]).criteria_array


#: float32 runs against the float64 NumPy reference (tests/reference.py), every criterion and
#: ẑ sample, relative: float32's own error sets it, 1.1e-4 measured under every instruction set.
FLOAT32_RTOL = 5e-3
#: float64 runs (``JAX_ENABLE_X64=1``) against the same reference: 1.3e-12 measured.
FLOAT64_RTOL = 1e-9
