"""One module per ``esojax`` sub-command: ``run(cfg)`` takes the composed Hydra config
(:mod:`esojax.config` reads its options)."""
