"""The docs state what is, each figure with its command: no numbered sessions of work in the
performance and reproducibility docs, the changelog or the experiments' READMEs; benchmarks named
as modules (``python -m benchmarks.NAME``); every experiments folder says the command that
regenerates it."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [
    ROOT / "CHANGELOG.md",
    ROOT / "docs" / "performance.md",
    ROOT / "docs" / "differences.md",
    ROOT / "docs" / "reproducibility.md",
    ROOT / "experiments" / "REPORT.md",
    *sorted((ROOT / "experiments").glob("*/README.md")),
    *sorted((ROOT / "experiments" / "universal").glob("universal*/README.md")),
]
FOLDERS = [p for p in sorted((ROOT / "experiments").iterdir()) if p.is_dir() and p.name != "__pycache__"]


def _name(path: Path) -> str:
    return str(path.relative_to(ROOT))


@pytest.mark.parametrize("document", DOCS, ids=_name)
def test_a_document_tells_no_sessions_of_work(document):
    found = re.findall(r".{0,30}\bsessions? [0-9]+.{0,30}", document.read_text())
    assert not found, f"{_name(document)}: {found}"


@pytest.mark.parametrize("document", [d for d in DOCS if d.name != "CHANGELOG.md"], ids=_name)
def test_a_document_runs_benchmarks_as_modules(document):
    found = re.findall(r"python3?\s+benchmarks/\S+", document.read_text())
    assert not found, f"{_name(document)}: {found} (python -m benchmarks.NAME)"


@pytest.mark.parametrize("folder", FOLDERS, ids=_name)
def test_an_experiments_folder_says_the_command_that_regenerates_it(folder):
    readme = folder / "README.md"
    assert readme.is_file(), f"{_name(folder)} has no README.md"
    assert re.search(r"`(esojax \w+|python -m [\w.]+)[^`]*`", readme.read_text()), (
        f"{_name(readme)} names no `esojax ...` or `python -m ...` command"
    )
