# Quenched perturbation of phi that breaks mirror symmetry (seeded per member)
amplitude: 1.0e-3
seed: 0
