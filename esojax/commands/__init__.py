"""One module per ``esojax`` sub-command: ``run(cfg)`` takes the composed Hydra config
(:mod:`esojax.config` reads its options)."""

# Each sub-command is a module of its own (``esojax.commands.NAME.run``).
__all__: list[str] = []
