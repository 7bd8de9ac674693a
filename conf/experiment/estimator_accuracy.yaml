# Paper Table 2 and Figs. 7-8: MAE / MAPE per criterion on each plant's test split.
name: estimator_accuracy
plants: [m1d, ns]
data_root: data     # data/<plant>/test; generated (12 000 samples) if missing
checkpoints: {m1d: null, ns: null}
seed: 0
