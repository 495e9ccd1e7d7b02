# Relax u to static equilibrium with phi held fixed before the dynamics
relax: true
relax_tol: 1.0e-4
relax_max_iter: 3000
