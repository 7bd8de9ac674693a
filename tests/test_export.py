"""The tuned observer outside esojax (docs/method.md §5.4): observer.json and observer.h against
esojax's own observer, in Python and compiled with the system C compiler."""

import dataclasses
import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest
from absl import logging as absl_logging

import esojax
from esojax import cli, export, recording
from esojax.controller import control
from esojax.noise import unit_noise
from esojax.simulation import loop_keys, trajectory
from esojax.tuning import TuneResult, bandwidth_choice
from tests.script import esojax_command, user_env

M1D_PARAMS = dict(b1=-12.0, b2=-20.0, b3=0.5, b4=0.5, b5=1.0, b6=0.5, b7=1.0)
#: (plant, params, λ, x0, σn): a second-order loop with an eigenvalue at the grid's edge, the same
#: with an actuator that saturates (±0.7 binds on 12 % of its steps: the observer is fed the
#: applied input), and a first-order one whose λ need fewer ZOH doublings than its design's
#: simulator takes.
LOOPS = {
    "m1d": (esojax.M1D, M1D_PARAMS, [-80.0, -30.0, -5.0], [0.5, -0.3], 0.02),
    "m1d, saturating": (
        dataclasses.replace(esojax.M1D, name="m1d_saturating", u_limits=(-0.7, 0.7)),
        M1D_PARAMS,
        [-80.0, -30.0, -5.0],
        [0.5, -0.3],
        0.02,
    ),
    "motor_speed": (
        esojax.MOTOR_SPEED,
        {n: sum(r) / 2 for n, r in esojax.MOTOR_SPEED.param_ranges.items()},
        [-150.0, -20.0],
        [2.0],
        0.05,
    ),
}
SEED = 3
RTOL = 1e-12
README = Path(__file__).resolve().parents[1] / "README.md"


def _result(lambdas, g_hat, k, dt) -> TuneResult:
    """A TuneResult holding only what the export reads."""
    lam = np.asarray(lambdas, np.float64)
    return TuneResult(
        lambdas=lam,
        gains=np.asarray(esojax.observer_gains(lam)),
        predicted={},
        J=0.0,
        candidates=lam[None],
        criteria=np.zeros((1, 4)),
        landscape=np.zeros(1),
        g_hat=g_hat,
        k=k,
        dt=dt,
    )


@pytest.fixture(scope="module", params=sorted(LOOPS))
def recorded(request):
    """One closed loop of esojax in float64: ``(plant, λ, u (N,), y (N,), ẑ (T, n+1), ẑ_{n+1} (N,),
    x0)``, y rebuilt from the loop's own noise stream (``fold_in(key(SEED), 0)``)."""
    plant, params, lambdas, x0, sigma = LOOPS[request.param]
    with jax.enable_x64(True):
        run, steps = trajectory(plant, params, lambdas, x0, sigma_n=sigma, seed=SEED)
        key = loop_keys(SEED, np.arange(1))[0]
        xi = np.asarray(unit_noise(key, plant.design.n_steps, np.float64, size=plant.design.decimation))
    assert run.z_hat.dtype == np.float64 and not run.diverged
    y = steps.x1 + sigma * xi
    return plant, np.array(lambdas), steps.u, y, run.z_hat, steps.d_hat, x0


def _worst(got: np.ndarray, want: np.ndarray) -> float:
    """The largest error relative to each channel's largest |value| (ẑ crosses zero)."""
    got, want = (np.reshape(a, (len(a), -1)) for a in (got, want))
    return float(np.max(np.abs(got - want) / np.abs(want).max(axis=0)))


def _applied(u: np.ndarray, plant) -> np.ndarray:
    """The rig's actuator: ``u`` clipped to the family's limits (these loops have no rate limit)."""
    return u if plant.u_limits is None else np.clip(u, *plant.u_limits)


def _agreement(z_all: np.ndarray, plant, z_hat: np.ndarray, d_hat: np.ndarray) -> float:
    """ẑ_q of every step ``(N, n+1)`` against esojax's record: ẑ at its record rate and the last
    channel at every step."""
    m = plant.design.decimation
    return max(_worst(z_all[::m], z_hat), _worst(z_all[:, -1], d_hat))


def test_observer_json_holds_the_results_numbers_and_steps_as_esojax(recorded, tmp_path):
    plant, lambdas, u, y, z_hat, d_hat, x0 = recorded
    result = _result(lambdas, plant.g_hat, plant.design.k, plant.design.dt)
    returned = result.export(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(export.FILES)  # no temporary left
    obs = json.loads((tmp_path / "observer.json").read_text())
    assert obs == returned
    n = plant.order
    assert obs["order"] == n and obs["dt"] == plant.design.dt and obs["g_hat"] == plant.g_hat
    assert obs["k"] == plant.design.k and obs["lambdas"] == lambdas.tolist()
    assert obs["l"] == result.gains.tolist()
    k = plant.design.k
    assert obs["K"] == ([k * k, 2 * k, 1.0] if n == 2 else [k, 1.0])
    phi, gamma_u, gamma_y = (np.array(obs[key], np.float64) for key in ("Phi", "Gamma_u", "Gamma_y"))
    assert phi.shape == (n + 1, n + 1) and gamma_u.shape == gamma_y.shape == (n + 1,)
    z = np.array([*x0, 0.0])
    z_all = np.empty((len(u), n + 1))
    for q in range(len(u)):
        z_all[q] = z
        z = phi @ z + gamma_u * u[q] + gamma_y * y[q]
    assert _agreement(z_all, plant, z_hat, d_hat) <= RTOL
    # The controller's law as stated: u_q = -(K·ẑ_q)/ĝ on esojax's own ẑ_q, then the actuator.
    m = plant.design.decimation
    u_json = -(z_hat @ np.array(obs["K"])) / obs["g_hat"]
    assert _worst(_applied(u_json, plant), u[::m]) <= RTOL
    np.testing.assert_allclose(u_json, control(tuple(z_hat.T), k, plant.g_hat), rtol=0, atol=1e-12)


PROGRAM = r"""
#include <stdio.h>
#include "observer.h"

/* stdin: n, the initial z_hat (ESOJAX_STATES numbers), then n lines "u y"; stdout: for every
 * step, z_hat before the step and esojax_control(z_hat). */
int main(void)
{
    long n;
    double z_hat[ESOJAX_STATES], u, y;
    if (scanf("%ld", &n) != 1)
        return 1;
    for (int i = 0; i < ESOJAX_STATES; i++)
        if (scanf("%lf", &z_hat[i]) != 1)
            return 1;
    for (long q = 0; q < n; q++) {
        if (scanf("%lf %lf", &u, &y) != 2)
            return 1;
        for (int i = 0; i < ESOJAX_STATES; i++)
            printf("%.17g ", z_hat[i]);
        printf("%.17g\n", esojax_control(z_hat));
        esojax_step(z_hat, u, y);
    }
    return 0;
}
"""


def test_the_compiled_header_reproduces_esojaxs_observer(recorded, tmp_path):
    compiler = shutil.which("cc")
    if compiler is None:
        pytest.skip("no C compiler (cc) on this machine")
    plant, lambdas, u, y, z_hat, d_hat, x0 = recorded
    _result(lambdas, plant.g_hat, plant.design.k, plant.design.dt).export(tmp_path)
    source = tmp_path / "rig.c"
    source.write_text(PROGRAM)
    binary = tmp_path / "rig"
    # C99 as the header promises, every warning an error: the header compiles clean in a rig's build.
    flags = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2"]
    command = [compiler, *flags, "-I", str(tmp_path), str(source), "-o", str(binary)]
    build = subprocess.run(command, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    lines = [str(len(u)), " ".join(map(repr, [*map(float, x0), 0.0]))]
    lines += [f"{a!r} {b!r}" for a, b in zip(u.tolist(), y.tolist(), strict=True)]
    run = subprocess.run([str(binary)], input="\n".join(lines) + "\n", capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    out = np.loadtxt(run.stdout.splitlines(), dtype=np.float64)
    z_all, u_c = out[:, :-1], out[:, -1]
    assert z_all.shape == (len(u), plant.order + 1)
    assert _agreement(z_all, plant, z_hat, d_hat) <= RTOL
    assert _worst(_applied(u_c, plant), u) <= RTOL  # esojax_control on the C observer's ẑ: the loop's u
    if plant.u_limits is not None:
        assert np.mean(_applied(u_c, plant) != u_c) > 0.05  # the limit binds: what was applied matters


RIG = r"""
#define U_MIN (-0.25)
#define U_MAX 0.25
static double sensor = 0.5, applied = 0.0;
static double read_sensor(void) { return sensor; }
static void write_actuator(double u) { applied = u; }
#include "readme.c"
#include <stdio.h>
int main(void)
{
    controller_start(sensor);
    for (int q = 0; q < 3; q++) {
        controller_tick();
        printf("%.17g\n", applied);
    }
    return 0;
}
"""


def test_the_readmes_rig_code_compiles_around_the_header(tmp_path):
    compiler = shutil.which("cc")
    if compiler is None:
        pytest.skip("no C compiler (cc) on this machine")
    (block,) = re.findall(r"```c\n(.*?)```", README.read_text(), re.S)
    (tmp_path / "readme.c").write_text(block)
    (tmp_path / "rig.c").write_text(RIG)
    _result([-40.0, -40.0, -10.0], -20.0, 4.0, 1e-3).export(tmp_path)
    flags = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]
    command = [compiler, *flags, "-I", str(tmp_path), str(tmp_path / "rig.c"), "-o", str(tmp_path / "rig")]
    build = subprocess.run(command, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    out = subprocess.run([str(tmp_path / "rig")], capture_output=True, text=True, check=True).stdout
    # ẑ_0 = [0.5, 0, 0]: u_0 = -16·0.5/(-20) = 0.4, clipped to the actuator's 0.25.
    applied = [float(v) for v in out.split()]
    assert len(applied) == 3 and applied[0] == 0.25 and all(abs(u) <= 0.25 for u in applied)


def test_the_header_holds_the_json_numbers_exactly(tmp_path):
    observer = _result([-60.0, -25.5, -3.25], -20.0, 4.0, 1e-3).export(tmp_path, dt=2.5e-4)
    header = (tmp_path / "observer.h").read_text()
    assert "#define ESOJAX_ORDER 2\n" in header and f"#define ESOJAX_DT ({observer['dt']!r})" in header
    for key in ("Gamma_u", "Gamma_y", "K"):
        assert "{" + ", ".join(map(repr, observer[key])) + "}" in header
    for row in observer["Phi"]:
        assert "{" + ", ".join(map(repr, row)) + "}" in header
    assert "void esojax_step(double *z_hat, double u, double y)" in header
    assert "double esojax_control(const double *z_hat)" in header


@pytest.mark.parametrize("lambdas", [[-80.0, -30.0, -5.0], [-40.0, -3.0]])
@pytest.mark.parametrize("dt", [1e-3, 0.012])
def test_the_export_at_another_period_is_the_exact_zoh_update(lambdas, dt, tmp_path):
    """Two held steps of dt/2 are one of dt, and Φ's eigenvalues are exp(λ dt): also at a coarse
    period that needs the doubling steps (dt·|λ| = 0.96, near the longest export allows)."""
    result = _result(lambdas, 2.0, 4.0, 1e-3)
    whole, half = (result.export(tmp_path / str(h), dt=h) for h in (dt, dt / 2))
    phi, phi2 = np.array(whole["Phi"]), np.array(half["Phi"])
    np.testing.assert_allclose(phi2 @ phi2, phi, rtol=0, atol=1e-12)
    for key in ("Gamma_u", "Gamma_y"):
        twice = phi2 @ np.array(half[key]) + np.array(half[key])
        np.testing.assert_allclose(twice, whole[key], rtol=1e-12, atol=1e-15)
    eig = np.sort(np.linalg.eigvals(phi).real)
    np.testing.assert_allclose(eig, np.sort(np.exp(np.array(lambdas) * dt)), rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("dt", [0, 0.0, -1e-3, math.nan, math.inf, -math.inf, "1ms", True])
def test_a_dt_that_is_not_a_positive_number_is_one_line_and_writes_nothing(dt, tmp_path):
    with pytest.raises(ValueError) as info:
        _result([-25.0, -25.0, -25.0], -20.0, 4.0, 1e-3).export(tmp_path / "rig", dt=dt)
    message = str(info.value)
    assert "\n" not in message and message.startswith("dt must be a positive finite number"), message
    assert not (tmp_path / "rig").exists()


def test_the_makers_record_the_loop_they_tuned_for(tmp_path):
    z_hat = np.zeros((1000, 3))
    nn = esojax.tune(esojax.load_estimator("m1d"), z_hat, [0.0, 0.0], [0.5, 0.5], {"IAE": 1.0}, sigma_n=0.0)
    assert (nn.g_hat, nn.k, nn.dt) == (esojax.M1D.g_hat, 4.0, 1e-3)
    bw = bandwidth_choice(nn)
    assert (bw.g_hat, bw.k, bw.dt) == (nn.g_hat, nn.k, nn.dt)
    # A loop in its own units: its ĝ and k, and the canonical design's dt in its time unit (0.004/k).
    loop = esojax.tune_universal(
        z_hat, [0.0, 0.0], [0.1, 0.2], {"IAE": 1.0}, order=2, g_hat=40.0, k=8.0, x_scale=0.5, sigma_n=0.0
    )
    assert (loop.g_hat, loop.k, loop.dt) == (40.0, 8.0, 0.0005)
    assert loop.export(tmp_path)["dt"] == 0.0005
    with pytest.raises(ValueError, match=r"does not record the loop's g_hat.*result.replace\(g_hat=...\)"):
        nn.replace(g_hat=None).export(tmp_path)


def test_esojax_tune_export_writes_both_files(tmp_path):
    recording.write_csv(
        tmp_path / "rec.csv", np.zeros((1000, 3)), period=0.01, sigma_n=0.0, x_test0=[0, 0], x0=[0.5, 0.5]
    )
    proc = subprocess.run(
        [*esojax_command(), "tune", "experiment=rec.csv", "export=rig", "export_dt=0.0005", "plot=null"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=user_env(),
    )
    assert proc.returncode == 0, proc.stderr
    observer = json.loads((tmp_path / "rig" / "observer.json").read_text())
    tuned = json.loads((tmp_path / "tune_result.json").read_text())
    assert observer["lambdas"] == tuned["lambdas"] and observer["dt"] == 0.0005
    assert (observer["g_hat"], observer["k"]) == (esojax.M1D.g_hat, 4.0)
    assert "#define ESOJAX_DT (0.0005)" in (tmp_path / "rig" / "observer.h").read_text()
    assert "observer.h" in proc.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (["export=rig", "export_dt=0"], "export_dt must be a positive finite number"),
        (["export=rig", "export_dt=-0.001"], "export_dt must be a positive finite number"),
        (["export=rig", "export_dt=nan"], "export_dt must be a positive finite number"),
        (["export=rig", "export_dt=fast"], "export_dt must be a positive finite number"),
        (["export_dt=0.001"], "give export=DIR too"),
    ],
)
def test_esojax_tune_bad_export_dt_is_one_line(args, message, tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")
    # As in test_cli_errors: Hydra's logging set-up closes handlers absl still writes to.
    monkeypatch.setattr(absl_logging.get_absl_handler().python_handler, "stream", sys.__stderr__)
    recording.write_csv(
        tmp_path / "rec.csv", np.zeros((1000, 3)), period=0.01, sigma_n=0.0, x_test0=[0, 0], x0=[0, 0]
    )
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["tune", "experiment=rec.csv", *args])
    err = capfd.readouterr().err
    lines = err.strip().splitlines()
    assert exit_info.value.code == 2 and len(lines) == 1, err
    assert lines[0].startswith("esojax tune: error: ") and message in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.csv"]  # nothing written
