# @package _global_
# Every esojax command's Hydra settings: no outputs/ folder, no change of directory, no log files.
defaults:
  - override /hydra/job_logging: disabled
  - override /hydra/hydra_logging: disabled

hydra:
  output_subdir: null
  run: {dir: .}
  job: {chdir: false}
