"""The installed ``esojax`` console script, as a user runs it (``pip install -e .`` puts it
beside the interpreter), and the environment the tests run it in."""

import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def esojax_command() -> list[str]:
    """``[path of the installed esojax script]``; fails the test when it is not installed."""
    script = Path(sys.executable).with_name("esojax")
    if not script.is_file():
        raise AssertionError(f"no console script at {script}: install the package (pip install -e .)")
    return [str(script)]


def user_env(tests_importable: bool = True) -> dict:
    """The caller's environment; ``tests_importable`` puts the repository on the path, so that
    the test families (``plant=benchmarks.plants.pendulum:PENDULUM``) import."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if tests_importable:
        env["PYTHONPATH"] = str(REPO)
    return env


def run_processes(command: list[str], n: int, *, env: dict, cwd=None, timeout: float = 600) -> list:
    """``command`` as the ``n`` processes of one multi-process JAX run on the loopback (one CPU
    device each, no cluster manager): ``[(returncode, stdout, stderr)]`` in process order. A
    process still running after ``timeout`` seconds is killed, so that none outlives the test."""
    import socket
    import subprocess

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {k: v for k, v in env.items() if k not in ("SLURM_NTASKS", "OMPI_COMM_WORLD_SIZE")}
    env["JAX_NUM_CPU_DEVICES"] = "1"
    procs = [
        subprocess.Popen(
            command + [f"coordinator=127.0.0.1:{port}", f"num_processes={n}", f"process_id={i}"],
            cwd=cwd,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(n)
    ]
    try:
        outputs = [p.communicate(timeout=timeout) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    return [(p.returncode, out, err) for p, (out, err) in zip(procs, outputs, strict=True)]
