"""``python -m esojax``: the ``esojax`` console script (:func:`esojax.cli.main`)."""

from esojax.cli import main

# Nothing to import: running the module runs the console script.
__all__: list[str] = []

main()
