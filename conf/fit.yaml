# esojax fit: from a plant family to a validated estimator within a wall-time budget.
# (esojax.fitting; docs/method.md §6.4.) Rerun the same command after an interruption: it continues.
defaults:
  - cli_defaults
  - plant: m1d
  - model: lean
  - _self_
  - distributed     # joining a multi-process run: conf/distributed.yaml

out: ???            # the fit's directory: estimator/, report.md and its figures, data/, train/
minutes: 20         # wall-time budget of the whole command, data and report included
seed: 0             # the fit's datasets and initial weights
init: auto          # start from another estimator: a directory, a family whose estimator ships ({shipped}), universal, or null (random weights); auto: universal where the family's design allows it (docs/method.md §7.5), else null
progress: true      # stage lines on stderr, and bars there on a terminal only
keep_data: true     # false: delete data/ (the splits, most of the bytes) once the report is written
