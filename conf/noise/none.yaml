amplitude: 0.0
seed: 0
