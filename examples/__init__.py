"""Plant families of your own, as a user writes them (examples/README.md): ``plant=examples.FILE:ATTR``."""
