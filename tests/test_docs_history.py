"""The docs state what is, each figure with its command: no numbered sessions of work in any
text file of the repository (docs, changelog, READMEs, docstrings, configs, scripts, records);
benchmarks named as modules (``python -m benchmarks.NAME``); every experiments folder has a
README.md that says the command that regenerates it, or is an output folder (a fit's report, an
estimator) that its parent's README names."""

import os
import re
import subprocess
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
SESSION = re.compile(r".{0,30}\bsessions? [0-9]+.{0,30}")
TEXT = {".md", ".py", ".yaml", ".yml", ".sh", ".json", ".jsonl", ".txt", ".toml", ".cfg", ".ini"}
SKIP = {".git", ".venv", "runs", "data", "__pycache__", "node_modules", "build", "dist"}


def _text_files() -> list[Path]:
    """The repository's text files: git's tracked ones where there is a git checkout, else a walk
    that leaves out the virtual environment, runs/, data/ and caches."""
    try:
        listed = subprocess.run(
            ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True, text=True
        ).stdout.split("\0")
        paths = [ROOT / name for name in listed if name]
    except (OSError, subprocess.CalledProcessError):
        paths = []
        for folder, subfolders, files in os.walk(ROOT):
            subfolders[:] = [name for name in subfolders if name not in SKIP]
            paths += [Path(folder) / name for name in files]
    return [path for path in paths if path.suffix in TEXT and path.is_file()]


def _output_folder(folder: Path) -> bool:
    """A folder a command wrote whole: an ``esojax fit`` report, or an estimator directory."""
    return (folder / "report.md").is_file() or (folder / "estimator.json").is_file()


def _name(path: Path) -> str:
    return str(path.relative_to(ROOT))


@pytest.mark.parametrize("document", DOCS, ids=_name)
def test_a_document_tells_no_sessions_of_work(document):
    found = re.findall(r".{0,30}\bsessions? [0-9]+.{0,30}", document.read_text())
    assert not found, f"{_name(document)}: {found}"


def test_no_file_of_the_repository_tells_sessions_of_work():
    found = [
        f"{_name(path)}: {hit}"
        for path in _text_files()
        for hit in SESSION.findall(path.read_text(errors="replace")[:2_000_000])
    ]
    assert not found, "\n".join(found)


def test_every_experiments_folder_has_a_readme_or_is_named_by_its_parents():
    missing = []
    for folder in sorted((ROOT / "experiments").rglob("*")):
        if not folder.is_dir() or "__pycache__" in folder.parts or (folder / "README.md").is_file():
            continue
        parent = folder.parent / "README.md"
        named = parent.is_file() and f"{folder.name}/" in parent.read_text()
        if not (_output_folder(folder) and named):
            missing.append(_name(folder))
    assert not missing, (
        f"experiments folders with no README.md, nor an output its parent's README names: {missing}"
    )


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
