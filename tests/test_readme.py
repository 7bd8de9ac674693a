"""The README's and the docs' examples, as written, so that no document drifts from the code and the
configs unnoticed. For README.md and every docs/*.md:

- each ```python block runs on its own, as a user would paste it;
- each shell command (a line of a ```bash block that starts ``esojax ``) composes — every key and
  group it names exists — and the quick ones run; paper-size jobs (generate, train, fit, experiment,
  ...) are composed only (``--cfg job``): running them is the experiments' business. ``plant=P``
  (the documents' placeholder for a family) becomes m1d;
- each ``python -m benchmarks.NAME --flag ...`` names a script that exists and flags it defines;
- each relative link points at a file, and a heading of it, that exist.

And each plant file of examples/ loads as ``plant=examples.FILE:ATTR`` (``esojax.get_plant``, which
checks it) and simulates; the README is the guide it was cut to.
"""

import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from absl import logging as absl_logging

import esojax
from esojax import cli

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: The documents whose examples are tested: the README and every file of docs/.
DOCUMENTS = [README, *sorted((ROOT / "docs").glob("*.md"))]
#: The documents whose links are checked: those, and the other guides that link into them.
LINKED = [
    *DOCUMENTS,
    ROOT / "CHANGELOG.md",
    ROOT / "examples" / "README.md",
    ROOT / "experiments" / "REPORT.md",
    *sorted((ROOT / "experiments").glob("*/README.md")),
]
#: Commands quick enough to run whole here.
RUN_WHOLE = ("simulate", "demo")
EXAMPLES = sorted(p for p in (ROOT / "examples").glob("*.py") if p.name != "__init__.py")
FENCE = re.compile(r"```[^\n]*\n.*?```", re.S)


def _name(document: Path) -> str:
    return str(document.relative_to(ROOT))


def commands_of(document: Path) -> list[str]:
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", document.read_text(), re.S):
        joined = re.sub(r"\\\n\s*", " ", block)  # line continuations
        for line in joined.splitlines():
            line = line.split(" #")[0].strip()  # trailing comments
            if line.startswith("esojax "):
                commands.append(line)
    return commands


def python_blocks_of(document: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", document.read_text(), re.S)


def _commands() -> list:
    """Every document's commands, each once (a command a second document repeats runs once)."""
    seen, params = set(), []
    for document in DOCUMENTS:
        for command in commands_of(document):
            if command not in seen:
                seen.add(command)
                params.append(pytest.param(command, id=f"{_name(document)}: {command}"))
    return params


COMMANDS = _commands()
PYTHON_BLOCKS = [
    pytest.param(document, index, id=f"{_name(document)} block {index}")
    for document in DOCUMENTS
    for index in range(len(python_blocks_of(document)))
]


def test_the_documents_have_their_commands():
    def subcommands(name):
        return {c.split()[1] for c in commands_of(ROOT / name)}

    seven = {"simulate", "generate", "train", "evaluate", "tune", "demo", "fit"}
    assert subcommands("README.md") >= seven
    assert subcommands("docs/commands.md") >= seven | {"experiment"}
    assert subcommands("docs/pretrained.md") >= {"generate", "train", "fit", "experiment"}
    assert len(COMMANDS) >= 30 and len(PYTHON_BLOCKS) >= 4


def test_the_readme_is_a_guide():
    """At most 300 lines, the two commands first (`.ci/run` runs the second), its sections, and a
    link to every file of docs/."""
    text = README.read_text()
    assert len(text.splitlines()) <= 300
    first = re.search(r"```bash\n(.*?)```", text, re.S).group(1)
    assert first == (
        'python3 -m venv .venv && .venv/bin/pip install -e ".[dev]" && .venv/bin/esojax demo\n'
        ".venv/bin/python -m pytest -q\n"
    )
    headings = re.findall(r"^## (.+)$", FENCE.sub("", text), re.M)
    for section in (
        "Glossary",
        "Python quick tour",
        "CLI quick tour",
        "Your own plant family",
        "First order",
        "Where to read on",
    ):
        assert section in headings
    for document in DOCUMENTS[1:]:
        assert f"(docs/{document.name})" in text, f"the README does not point to docs/{document.name}"
    for example in EXAMPLES:
        assert f"(examples/{example.name})" in text, f"the README does not point to examples/{example.name}"


@pytest.mark.parametrize("command", COMMANDS)
def test_a_documented_command_works_as_written(command, tmp_path, monkeypatch, capsys):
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


def _recording_blocks() -> list:
    """Each bash block of a document that writes a recording (``record=``) and tunes it: its
    recordings and tunings run whole, in order, in one folder, as a new user pastes them."""
    params = []
    for document in DOCUMENTS:
        for index, block in enumerate(re.findall(r"```bash\n(.*?)```", document.read_text(), re.S)):
            commands = [
                c
                for c in commands_of_block(block)
                if c.startswith("esojax tune ") or (c.startswith("esojax simulate ") and " record=" in c)
            ]
            if any(" record=" in c for c in commands) and any(c.startswith("esojax tune ") for c in commands):
                params.append(pytest.param(commands, id=f"{_name(document)} block {index}"))
    return params


def commands_of_block(block: str) -> list[str]:
    joined = re.sub(r"\\\n\s*", " ", block)
    return [line.split(" #")[0].strip() for line in joined.splitlines()]


@pytest.mark.parametrize("commands", _recording_blocks())
def test_a_documented_recording_is_written_and_tuned_as_pasted(commands, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")
    monkeypatch.setattr(absl_logging.get_absl_handler().python_handler, "stream", sys.__stderr__)
    for command in commands:
        try:
            cli.main(command.split()[1:])
        except SystemExit as exc:
            pytest.fail(f"`{command}` exited {exc.code}: {capsys.readouterr().err.strip()}")
        out = capsys.readouterr().out
        if command.startswith("esojax tune "):
            assert "λ = " in out and "written: " in out, out


def test_the_readme_shows_a_recording_to_tune():
    assert any("README.md" in p.id for p in _recording_blocks())


def _check_a_family(value):
    esojax.simulate(
        value,
        {n: sum(r) / 2 for n, r in value.param_ranges.items()},
        esojax.bandwidth(25.0, order=value.order),
        [0.1] * value.order,
        n_steps=1000,
    )


@pytest.mark.parametrize(("document", "index"), PYTHON_BLOCKS)
def test_a_documented_python_example_runs_as_written(document, index):
    """Each Python block runs on its own, as a user would paste it; a family it defines is checked."""
    namespace = {}
    block = python_blocks_of(document)[index]
    exec(compile(block, f"{_name(document)} python block {index}", "exec"), namespace)
    for value in namespace.values():
        if isinstance(value, esojax.Plant):
            _check_a_family(value)


def test_a_documented_benchmark_exists_with_its_options():
    """`python -m benchmarks.NAME --flag ...` in a document: the script and each flag exist, and no
    document runs a benchmark as a file (they are modules of the repository)."""
    found = 0
    for document in DOCUMENTS:
        text = document.read_text()
        as_file = re.search(r"python\s+benchmarks/", text)
        assert not as_file, f"{_name(document)}: python benchmarks/..., not python -m benchmarks.NAME"
        spans = re.findall(r"`python\s+-m\s+(benchmarks\.[^`]+)`", text) + re.findall(
            r"^python\s+-m\s+(benchmarks\..+)$", re.sub(r"\\\n\s*", " ", text), re.M
        )
        for span in spans:
            module, *rest = span.split()
            script = module.replace(".", "/") + ".py"
            assert (ROOT / script).is_file(), f"{_name(document)}: no {script}"
            source = (ROOT / script).read_text()
            for flag in (a for a in rest if a.startswith("--")):
                assert f'"{flag}"' in source, f"{_name(document)}: {script} has no option {flag}"
            found += 1
    assert found >= 10


def _slug(heading: str) -> str:
    """A heading's anchor as GitHub writes it."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(document: Path) -> set[str]:
    anchors, counts = set(), {}
    for heading in re.findall(r"^#+ (.+)$", FENCE.sub("", document.read_text()), re.M):
        slug = _slug(heading)
        n = counts.get(slug, 0)
        counts[slug] = n + 1
        anchors.add(slug if n == 0 else f"{slug}-{n}")
    return anchors


def test_every_link_between_the_documents_resolves():
    checked = 0
    for document in LINKED:
        text = re.sub(r"`[^`]*`", "", FENCE.sub("", document.read_text()))
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+:", target):
                continue  # https:, mailto:
            path, _, anchor = target.partition("#")
            linked = (document.parent / path).resolve() if path else document
            assert linked.exists(), f"{_name(document)}: {target} does not exist"
            if anchor:
                assert linked.suffix == ".md" and anchor in _anchors(linked), (
                    f"{_name(document)}: {target}: no such heading"
                )
            checked += 1
    assert checked >= 40


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_an_example_plant_file_loads_and_simulates(path):
    module = importlib.import_module(f"examples.{path.stem}")
    names = [n for n, v in vars(module).items() if isinstance(v, esojax.Plant)]
    assert names, f"{path.name} defines no esojax.Plant"
    for name in names:
        plant = esojax.get_plant(f"examples.{path.stem}:{name}")  # checked as every command checks it
        assert plant is getattr(module, name)
        _check_a_family(plant)
        rollout = esojax.simulate(
            plant,
            {n: sum(r) / 2 for n, r in plant.param_ranges.items()},
            esojax.bandwidth(plant.design.basic_omega0, order=plant.order),
            [0.5] * plant.order,
            sigma_n=plant.sigma_n_range[1],
        )
        assert not rollout.diverged and all(np.isfinite(v) for v in rollout.criteria.values())


def test_an_example_runs_from_the_repository_root_as_written():
    """The README's `esojax simulate plant=examples.my_arm:ARM ...`, through the installed script,
    from the repository root with nothing on PYTHONPATH."""
    script = Path(sys.executable).with_name("esojax")
    if not script.exists():
        pytest.skip("no installed esojax console script beside this Python")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run(
        [str(script), "simulate", "plant=examples.my_arm:ARM", "lambdas=[-40,-40,-10]", "plot=null"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0 and "IAE = " in proc.stdout, proc.stderr
