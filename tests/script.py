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
    the test families (``plant=tests.plants.pendulum:PENDULUM``) import."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if tests_importable:
        env["PYTHONPATH"] = str(REPO)
    return env
