# Paper Figs. 5-6: histograms of the four criteria over each plant's training set.
name: dataset_histograms
plants: [ns, m1d]
data_root: data     # data/<plant>; a missing training split is generated (about 2 min per plant)
seed: 0
bins: 60
