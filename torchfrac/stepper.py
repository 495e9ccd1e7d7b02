"""Time stepping: ``init_fn(model, u, p, phi) -> State`` and ``step_fn(model, state, dt) -> State``.

Scheme (``verlet_midpoint``), second order in dt for u and phi:

1. half kick      p* = p + dt/2 beta^2 F(u, phi)
2. phi predictor  phi* = max(phi + dt/2 min(0, R(u, p, phi)), sqrt(theta) phi)
3. drift          u' = u + dt p* / M(phi*)
4. phi step       phi' = max(phi + dt min(0, R*), theta phi), with R* the rate at
                  (phi*, v* = p*/M(phi*)) and the cell energy (W(u) + W(u'))/2;
                  theta = ``model.phi_keep`` (0.5: phi at most halves in a step;
                  0: plain clamp at phi >= 0)
5. half kick      p' = p* + dt/2 beta^2 F(u', phi')
6. void quench    p' = 0 on void nodes (every cell around them broken; only
                  with f = g and ``material.void_quench``), their kinetic
                  energy counted as dissipated (docs/numerics.md, "Void nodes")

The strain energy W and stress of u' do not depend on phi, so one strain
evaluation per step serves both step 4 and step 5 (W(u) is carried in the
State).

Written with the momentum p = M du/dt, the u-equation ``d(M u_t)/dt = F``
has no velocity-dependent force (the paper's ``-rho f_t u_t`` term is the
``dM/dt`` part of ``d(M u_t)/dt``), so steps 1, 3, 5 are velocity Verlet and
time-reversible for fixed phi. See docs/numerics.md.
"""

from __future__ import annotations

import math

import torch

from torchfrac.model import Model, cell_weights, nodal_mass, phi_rate, quench_void, strain_energy, stress_force
from torchfrac.state import State


def init_fn(model: Model, u: torch.Tensor, p: torch.Tensor, phi: torch.Tensor, dissipated: torch.Tensor | None = None) -> State:
    """Build a State with its cached force and phi-rate."""
    _, g_c, dg_c = cell_weights(model, phi)
    Wc, sig = strain_energy(model, u)
    force = stress_force(model, sig, g_c)
    p = p * model.free
    v = p / nodal_mass(model, g_c)
    rate = phi_rate(model, phi, v, Wc, dg_c)
    if dissipated is None:
        dissipated = torch.zeros(u.shape[0], dtype=u.dtype, device=u.device)
    return State(u=u, p=p, phi=phi, force=force, rate=rate, strain=Wc, dissipated=dissipated)


def limited_phi(phi: torch.Tensor, rate: torch.Tensor, h: float, keep: float) -> torch.Tensor:
    """``max(phi + h min(0, rate), keep phi)``: irreversible, >= 0, and at most a drop to ``keep`` phi."""
    return torch.maximum(phi + h * torch.clamp(rate, max=0.0), keep * phi)


def step_fn(model: Model, s: State, dt: float) -> State:
    """Advance every member by one step dt (tau). Pure; no host syncs."""
    b2dt = (0.5 * dt) * model.beta**2
    p_h = s.p + b2dt * s.force
    phi_h = limited_phi(s.phi, s.rate, 0.5 * dt, math.sqrt(model.phi_keep))
    _, g_h, dg_h = cell_weights(model, phi_h)
    v_h = p_h / nodal_mass(model, g_h)
    u1 = s.u + dt * v_h
    W1, sig1 = strain_energy(model, u1)
    r_m = phi_rate(model, phi_h, v_h, 0.5 * (s.strain + W1), dg_h)
    phi1 = limited_phi(s.phi, r_m, dt, model.phi_keep)
    _, g1, dg1 = cell_weights(model, phi1)
    f1 = stress_force(model, sig1, g1)
    p1 = p_h + b2dt * f1
    M1 = nodal_mass(model, g1)
    dphi = phi1 - s.phi
    diss = s.dissipated + (2.0 * model.grid.dx**2 / dt) * (model.area * dphi * dphi).sum(dim=(1, 2, 3))
    if model.quenches:
        p1, removed = quench_void(model, p1, M1)
        diss = diss + removed
    r1 = phi_rate(model, phi1, p1 / M1, W1, dg1)
    return State(u=u1, p=p1, phi=phi1, force=f1, rate=r1, strain=W1, dissipated=diss)


def advance(model: Model, s: State, dt: float, n_steps: int, step=step_fn) -> State:
    """Apply ``step`` n_steps times."""
    for _ in range(n_steps):
        s = step(model, s, dt)
    return s
