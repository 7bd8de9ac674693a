# @package _global_
# The shipped estimators' first stage (docs/pretrained.md; esojax.train_config.SHIPPED_RECIPE): the
# lean model, Adam at 1e-3 on a cosine schedule over 26 epochs, loss=log_mse. TrainConfig's defaults.
