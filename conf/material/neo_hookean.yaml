# Regularised incompressible neo-Hookean solid, f(phi) = g(phi) (the paper's model)
elasticity: neo_hookean
mass: degraded
ell0_over_xi: 0.29
beta: 0.28
J_min: 0.2
J_guard: 0.1
residual: 1.0e-6
# Zero the momentum of void nodes (every cell around them broken) after each step (docs/numerics.md)
void_quench: true
