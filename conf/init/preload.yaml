# The seed crack relaxed with u and phi at G0/Gamma0 = min(load, preload) (a static equilibrium below the
# Griffith threshold), then the strip stretched uniformly to the load (docs/numerics.md, "Initial state")
start: preload
preload: 0.9
# then the uniform stretch to the load rises smoothly over ramp_time tau (0: at once)
ramp_time: 5.0
relax_tol: 1.0e-6
relax_max_iter: 3000
multigrid: true
phi_tol: 1.0e-5
# the first u relaxation (at the seed crack) stops after at most this many V-cycles: it only brings u near
# equilibrium for the phi relaxation; the last u relaxation still goes to relax_tol (0: no cap)
seed_max_cycles: 60
