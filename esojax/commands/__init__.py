"""One module per ``esojax`` sub-command: ``run(cfg)`` takes the composed Hydra config."""
