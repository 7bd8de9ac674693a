# @package _global_
# The paper's recipe (docs/method.md §3.5; esojax.train_config.PAPER_RECIPE): its model, Adam at a
# constant 1e-4 for 100 epochs, loss=mse (the paper names no loss). Any option given beside it wins.
defaults:
  - override /model: paper

lr: 1e-4
epochs: 100
loss: mse
schedule: constant
