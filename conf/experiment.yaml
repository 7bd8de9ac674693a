# esojax experiment NAME: reproduce one of the paper's tables or figures under experiments/NAME/.
defaults:
  - experiment: criteria_vs_bandwidth
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

out_root: experiments  # each experiment writes under out_root/NAME/

hydra:
  output_subdir: null
  run: {dir: .}
  job: {chdir: false}
