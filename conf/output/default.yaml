interval: 1.0
path: null
plot: true
snapshot_times: []
snapshot_interval: null
progress: true
summary: true
