"""The console script, run as a user runs it: a subprocess from outside the repository."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def esojax(*args, cwd):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run(
        [sys.executable, "-m", "esojax", *args], capture_output=True, text=True, cwd=cwd, env=env
    )


def test_simulate_prints_criteria_and_saves_plot(tmp_path):
    proc = esojax("simulate", "plant=m1d", "lambdas=[-30,-30,-20]", "sigma_n=0.005",
                  f"plot={tmp_path / 'loop.png'}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    for name in ("IAE", "IAC", "IACD", "IADEE"):
        assert f"{name} = " in proc.stdout
    assert (tmp_path / "loop.png").stat().st_size > 10_000
    assert not (tmp_path / "outputs").exists()


def test_simulate_user_plant_from_its_own_config(tmp_path):
    proc = esojax("simulate", "plant=pendulum", f"hydra.searchpath=[file://{REPO / 'tests/conf'}]",
                  "plot=null", "params.c1=7.5", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "IAE = " in proc.stdout


@pytest.mark.parametrize(
    "override, message",
    [("lambdas=[-25,2,-25]", "lambdas"), ("sigma_n=-1", "sigma_n"), ("x0=[1,2,3]", "x0")],
)
def test_bad_override_is_one_line_without_traceback(tmp_path, override, message):
    proc = esojax("simulate", override, f"plot={tmp_path / 'x.png'}", cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.png").exists()


def test_unknown_command(tmp_path):
    proc = esojax("fly", cwd=tmp_path)
    assert proc.returncode == 2 and "unknown command 'fly'" in proc.stderr
