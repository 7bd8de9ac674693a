"""The public surface (issue #48): ``__all__`` in every module, each name there present there, no
name public in two modules, and benchmarks/ and experiments/ on public names only."""

import ast
import importlib
import pkgutil
import re
import types
from pathlib import Path

import pytest

import esojax

ROOT = Path(__file__).resolve().parents[1]

#: Packages whose ``__all__`` re-exports their submodules' names (each the same object).
REEXPORTING = ("esojax", "esojax.plants")

#: Names public in several modules on purpose, each module's own.
SHARED = {
    "FORMAT_VERSION": {"esojax.data", "esojax.estimator", "esojax.fitting", "esojax.run_directory"},
    "write": {"esojax.export", "esojax.recording"},  # the observer's files; a recording's file
}

#: Runners: every sub-command and experiment module exports its own ``run``.
RUNNERS = ("esojax.commands.", "esojax.experiments.")


def module_names() -> list[str]:
    names = ["esojax"]
    names += [m.name for m in pkgutil.walk_packages(esojax.__path__, "esojax.")]
    return sorted(names)


def importable(name: str) -> bool:
    return name != "esojax.__main__"  # importing it runs the console script


def module_all(name: str) -> list[str]:
    if importable(name):
        return list(importlib.import_module(name).__all__)
    path = ROOT / (name.replace(".", "/") + ".py")
    for node in ast.parse(path.read_text()).body:
        target = getattr(node, "target", None) or (node.targets[0] if isinstance(node, ast.Assign) else None)
        if isinstance(target, ast.Name) and target.id == "__all__":
            return list(ast.literal_eval(node.value))
    raise AssertionError(f"{name} has no __all__")


def test_every_public_name_of_the_package_resolves():
    for name in esojax.__all__:
        assert getattr(esojax, name) is not None, name
    assert sorted(esojax.__all__) == sorted(set(esojax.__all__))


@pytest.mark.parametrize("name", module_names())
def test_every_module_has_an_all_of_names_it_has(name):
    public = module_all(name)
    assert len(public) == len(set(public)), f"{name}.__all__ repeats a name"
    assert not [n for n in public if n.startswith("_")], f"{name}.__all__ lists an underscored name"
    if importable(name):
        module = importlib.import_module(name)
        missing = [n for n in public if not hasattr(module, n)]
        assert not missing, f"{name}.__all__ names what it does not have: {missing}"


def test_no_name_is_public_in_two_modules():
    where: dict[str, set[str]] = {}
    for name in module_names():
        if name in REEXPORTING:
            continue
        for public in module_all(name):
            if public == "run" and name.startswith(RUNNERS):
                continue
            where.setdefault(public, set()).add(name)
    twice = {n: sorted(m) for n, m in where.items() if len(m) > 1 and SHARED.get(n) != m}
    assert not twice, f"public in several modules: {twice}"


@pytest.mark.parametrize("package", REEXPORTING)
def test_a_package_reexports_its_modules_names_themselves(package):
    module = importlib.import_module(package)
    for name in module.__all__:
        value = getattr(module, name)
        if isinstance(value, types.ModuleType):
            continue
        owners = [
            m
            for m in module_names()
            if m not in REEXPORTING
            and importable(m)
            and name in module_all(m)
            and m.startswith(package + ".")
        ]
        assert len(owners) == 1, f"{package}.{name}: public in {owners}"
        assert getattr(importlib.import_module(owners[0]), name) is value


def test_getattr_hands_out_submodules():
    # Documented in esojax/__init__.py: a submodule is an attribute, as in an eager package.
    for name in ("tuning", "simulation", "trust", "plants"):
        assert esojax.__getattr__(name) is importlib.import_module(f"esojax.{name}")
    assert esojax.data is importlib.import_module("esojax.data")
    with pytest.raises(AttributeError, match="no attribute 'no_such_module'"):
        esojax.__getattr__("no_such_module")


#: ``from esojax... import`` (parenthesised over lines too), and an underscored name after it.
FROM_IMPORT = re.compile(r"^\s*from (esojax[\w.]*) import (\([^)]*\)|[^\n]*)", re.M)
#: A module of esojax bound to a name: ``import esojax.x as y``, ``from esojax import x``.
MODULE_ALIAS = re.compile(r"^\s*import (esojax[\w.]*)(?: as (\w+))?", re.M)


def private_uses(source: str) -> list[str]:
    source = re.sub(r"#[^\n]*", "", source)
    found = []
    aliases = {"esojax"}
    for module, names in FROM_IMPORT.findall(source):
        for item in re.split(r"[,()\n]+", names):
            if not item.split():
                continue
            name, bound = item.split()[0], item.split()[-1]  # "x" or "x as y"
            if re.match(r"_[a-z]", name):
                found.append(f"from {module} import {name}")
            elif (ROOT / module.replace(".", "/") / name).is_dir() or (
                ROOT / module.replace(".", "/") / f"{name}.py"
            ).is_file():
                aliases.add(bound)
    for module, alias in MODULE_ALIAS.findall(source):
        aliases.add(alias or module.split(".")[0])
    # An esojax module's underscored attribute: esojax._x, esojax.data._x, data._x, ...
    bound = "|".join(sorted(map(re.escape, aliases)))
    pattern = rf"\b(?:{bound})(?:\.[a-z]\w*)*\._[a-z]\w*"
    found += re.findall(pattern, source)
    return found


def esojax_private_names() -> set[str]:
    """Every underscored method and attribute esojax defines (``def _x``, ``self._x = ...``)."""
    names = set()
    for path in (ROOT / "esojax").rglob("*.py"):
        pairs = re.findall(r"\bdef (_[a-z]\w*)|self\.(_[a-z]\w*) =", path.read_text())
        names |= {n for pair in pairs for n in pair}
    return names - {""}


def test_the_private_use_check_finds_what_it_should():
    source = (
        "from esojax.estimator import Estimator, _predict_on_grid\n"
        "from esojax.tuning import (\n    candidates,\n    _grid,\n)\n"
        "from esojax import data\nimport esojax.trust as trust\n"
        "data._concatenated(1)\ntrust._x\nesojax.tuning._grid\nargs._worker\n"
    )
    assert private_uses(source) == [
        "from esojax.estimator import _predict_on_grid",
        "from esojax.tuning import _grid",
        "data._concatenated",
        "trust._x",
        "esojax.tuning._grid",
    ]


@pytest.mark.parametrize("folder", ["benchmarks", "experiments"])
def test_benchmarks_and_experiments_use_public_names_only(folder):
    private = esojax_private_names()
    found = {}
    for path in sorted((ROOT / folder).rglob("*.py")):
        source = path.read_text()
        uses = private_uses(source)
        # An esojax object's underscored method or attribute (estimator._replicated_params).
        uses += [m for m in re.findall(r"\w\.(_[a-z]\w*)\b", source) if m in private]
        if uses:
            found[str(path.relative_to(ROOT))] = uses
    assert not found, f"underscored esojax names used: {found}"
