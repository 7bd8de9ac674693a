"""Experiments that reproduce the paper: ``esojax experiment NAME`` -> ``experiments/NAME/``.

Each module has ``run(cfg, out: Path) -> str``: it writes its figures and tables under
``out`` and returns the markdown table it printed.
"""

# Each experiment is a module of its own (``esojax.experiments.NAME.run``).
__all__: list[str] = []
