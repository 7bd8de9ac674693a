"""The README's shell commands, as written: each composes (every key and group it names exists),
and the quick ones run. So the README cannot drift from the configs unnoticed.

Paper-size jobs (generate, train, fit) are composed only (``--cfg job``): running them is the
experiments' business. ``plant=P`` (the README's placeholder for a family) becomes m1d.
"""

import re
import sys
from pathlib import Path

import pytest
from absl import logging as absl_logging

from esojax import cli

README = Path(__file__).resolve().parents[1] / "README.md"
#: Commands quick enough to run whole here.
RUN_WHOLE = ("simulate", "demo")


def readme_commands() -> list[str]:
    text = README.read_text()
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        joined = re.sub(r"\\\n\s*", " ", block)  # line continuations
        for line in joined.splitlines():
            line = line.split(" #")[0].strip()  # trailing comments
            if line.startswith("esojax "):
                commands.append(line)
    return commands


COMMANDS = readme_commands()


def test_the_readme_has_its_commands():
    assert len(COMMANDS) >= 15 and {c.split()[1] for c in COMMANDS} >= {
        "simulate",
        "generate",
        "train",
        "evaluate",
        "tune",
        "demo",
        "fit",
    }


@pytest.mark.parametrize("command", COMMANDS)
def test_a_readme_command_works_as_written(command, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")
    # As in test_cli_errors: Hydra's logging set-up closes handlers absl still writes to.
    monkeypatch.setattr(absl_logging.get_absl_handler().python_handler, "stream", sys.__stderr__)
    argv = [a.replace("plant=P", "plant=m1d") if a == "plant=P" else a for a in command.split()[1:]]
    whole = argv[0] in RUN_WHOLE
    try:
        cli.main(argv if whole else [*argv, "--cfg", "job"])
    except SystemExit as exc:
        pytest.fail(f"`{command}` exited {exc.code}: {capsys.readouterr().err.strip()}")
    out = capsys.readouterr().out
    assert ("IAE" in out) if whole else out.strip()


PYTHON_BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


@pytest.mark.parametrize("index", range(len(PYTHON_BLOCKS)))
def test_a_readme_python_example_runs_as_written(index):
    """Each Python block runs on its own, as a user would paste it; a family it defines is checked."""
    import esojax

    namespace = {}
    exec(compile(PYTHON_BLOCKS[index], f"README.md python block {index}", "exec"), namespace)
    for value in namespace.values():
        if isinstance(value, esojax.Plant):
            esojax.simulate(
                value,
                {n: sum(r) / 2 for n, r in value.param_ranges.items()},
                esojax.bandwidth(25.0, order=value.order),
                [0.1] * value.order,
                n_steps=1000,
            )
