# Release the seed crack from the uniformly stretched strip (no relaxation)
relax: false
relax_tol: 1.0e-4
relax_max_iter: 3000
