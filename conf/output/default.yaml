interval: 1.0
path: null
plot: true
snapshot_times: []
progress: true
summary: true
