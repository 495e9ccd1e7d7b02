"""Where the energy of a running crack goes: profiles behind and ahead of the tip, from a checkpoint.

    python scripts/studies/energy_budget.py RUN_DIR_OR_CHECKPOINT [--samples 10] [--interval 1.0] [--plot tip.png]

Resumes the checkpoint in memory (nothing is written) and advances ``--samples`` intervals of
``--interval`` tau (a treadmill does not shift meanwhile: keep samples x interval x v well below the
room ahead of the tip). Per member it prints, in Gamma_0 per unit length of x (Gamma_0 = 2.8663 e_c xi):

- in bins of x - x_tip, averaged over the samples, the column integrals over y of the degraded
  elastic energy, the kinetic energy and the surface energy (what the crack leaves behind it; far
  ahead the surface energy is that of the quenched noise), and the dissipation 2D per unit crack
  advance accumulated step by step exactly as the stepper counts it, with its sum from the far
  right (how far behind the tip energy is still dissipated);
- the J-integral's G on rectangles of half length L = 4 ... 32 xi at the run's half height h, and on the
  run's rectangle with h/2, 2h and (2L, 2h) (mean and spread over the samples): the energy flowing into a
  rectangle is everything dissipated and stored as surface energy inside it, so G(L) grows where the band
  widens inside the larger rectangle;
- G0, and per unit advance the surface energy the wake keeps far behind, the dissipation 2D (in the
  table, and further ahead, where a treadmill's entering noise relaxes), the
  kinetic energy the void quench removes (counted as dissipated by the stepper, not part of 2D), and the
  rest (G0 minus these: the energy that leaves with the wake's waves and strain, plus, while the crack
  is not yet steady, the growth of the fields about it; the run's series give that growth).

With ``--plot PNG`` it also draws, per member at the last sample, phi about the tip and, against
x - x_tip, the width of the broken band (phi < 1/2) and the opening u_y(y0 + h) - u_y(y0 - h) across the
crack line at h = 1 and 5 xi: where the band widens behind the tip and how the faces swing.

docs/notes/energy-budget-small-treadmills.md gives the measured budgets.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from omegaconf import OmegaConf

from torchfrac.checkpoint import load_checkpoint
from torchfrac.diagnostics.jintegral import G_on_rectangles
from torchfrac.geometry.loading import GAMMA0_OVER_ECXI
from torchfrac.grid import cell_avg
from torchfrac.model import cell_weights, elastic_density, nodal_mass, surface_density
from torchfrac.simulation import Simulation

GAMMA0 = GAMMA0_OVER_ECXI
"""Quasi-static fracture energy Gamma_0 = 4 I e_c xi (MODEL.md), the project's constant."""
HALF_LENGTHS = (4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 20.0, 24.0, 28.0, 32.0)


def column_profiles(sim: Simulation) -> dict[str, np.ndarray]:
    """Per member and cell column ``[B, nx-1]``: elastic, kinetic and surface energy integrated over y (e_c xi)."""
    m, s, dx = sim.model, sim.state, sim.grid.dx
    M = nodal_mass(m, cell_weights(m, s.phi)[1])
    dens = {
        "elastic": elastic_density(m, s.u, s.phi),
        # the nodal kinetic energy shared among the node's cells (a quarter each), per unit area
        "kinetic": cell_avg((s.p * s.p).sum(dim=1, keepdim=True) / M, m.st) / (dx * dx * 2.0 * m.ec * m.beta**2),
        "surface": surface_density(m, s.phi),
    }
    return {k: (x[:, 0].sum(dim=1) * dx).double().cpu().numpy() for k, x in dens.items()}


def advance_counting(sim: Simulation, n: int) -> np.ndarray:
    """Advance ``n`` single steps; return the dissipation per node column ``[B, nx]`` (e_c xi^2), counted
    as the stepper counts it (2 dx^2 V_n dphi^2 / dt per node and step)."""
    m, dx, dt = sim.model, sim.grid.dx, sim.dt
    acc = torch.zeros(sim.state.phi.shape[0], sim.grid.nx, dtype=torch.float64)
    for _ in range(n):
        phi0 = sim.state.phi
        sim.advance(1)
        d = sim.state.phi - phi0
        acc += ((2.0 * dx * dx / dt) * (m.area * d * d)).sum(dim=(1, 2)).double().cpu()
    return acc.numpy()


def rectangles(sim: Simulation) -> list[tuple[float, float]]:
    """(half length, half height) in xi: HALF_LENGTHS at the run's half height, then the run's rectangle
    with half and twice its height and twice both its sizes."""
    L, h = sim.J_half_length, sim.J_half_height
    return [(x, h) for x in HALF_LENGTHS] + [(L, 0.5 * h), (L, h), (L, 2.0 * h), (2.0 * L, 2.0 * h)]


def J_scan(sim: Simulation, tx: np.ndarray, ty: np.ndarray, vx: np.ndarray, vy: np.ndarray) -> np.ndarray:
    """G (Gamma_0) ``[len(rectangles(sim)), B]`` on the rectangles of :func:`rectangles`."""
    return G_on_rectangles(sim.model, sim.state, tx - sim.window_offset, ty, vx, vy, rectangles(sim)) / GAMMA0


def plot_tip(sim: Simulation, path: str, behind: float) -> None:
    """PNG of phi about each member's tip, the band's phi < 1/2 width and the crack's opening (module doc)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dx, B = sim.grid.dx, len(sim.members)
    tx, _ = sim.tip()
    y = np.arange(sim.grid.ny) * dx - 0.5 * sim.grid.H
    fig, axes = plt.subplots(2, B, figsize=(7 * B, 6), squeeze=False, sharex="col")
    for b in range(B):
        x = np.arange(sim.grid.nx) * dx - (tx[b] - sim.window_offset[b])
        sel = (x >= -behind) & (x <= 10.0)
        phi = sim.state.phi[b, 0].double().cpu().numpy()
        uy = sim.state.u[b, 1].double().cpu().numpy()
        ax = axes[0, b]
        im = ax.pcolormesh(x[sel], y, phi[:, sel], shading="auto", cmap="gray", vmin=0.0, vmax=1.0)
        fig.colorbar(im, ax=ax, label="phi")
        ax.set_ylim(-min(10.0, 0.5 * sim.grid.H), min(10.0, 0.5 * sim.grid.H))
        ax.set_ylabel("y [xi]")
        ax.set_title(f"member {b}: G0/Gamma0 = {sim.members[b].G0_over_Gamma0}, t = {sim.t:.1f} tau")
        ax = axes[1, b]
        ax.plot(x[sel], (phi < 0.5).sum(axis=0)[sel] * dx, "k", label="band width (phi < 1/2)")
        j0 = int(np.argmin(np.abs(y)))
        for h in (1.0, 5.0):
            k = max(1, round(h / dx))
            if j0 - k >= 0 and j0 + k < sim.grid.ny:
                ax.plot(x[sel], (uy[j0 + k] - uy[j0 - k])[sel], label=f"opening u_y(+{k * dx:.2f}) - u_y(-{k * dx:.2f})")
        ax.set_xlabel("x - x_tip [xi]")
        ax.set_ylabel("[xi]")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", help="a checkpoint.pt or the run directory holding one")
    ap.add_argument("--samples", type=int, default=10, help="number of intervals averaged")
    ap.add_argument("--interval", type=float, default=1.0, help="tau between samples")
    ap.add_argument("--bin", type=float, default=2.0, help="bin width in x - x_tip (xi)")
    ap.add_argument("--behind", type=float, default=40.0, help="how far behind the tip the table goes (xi)")
    ap.add_argument("--plot", default=None, help="PNG of phi, band width and opening about the tip")
    a = ap.parse_args(argv)
    ck = load_checkpoint(a.checkpoint)
    cfg = OmegaConf.to_container(OmegaConf.create(ck["config_yaml"]), resolve=True)
    cfg["resume"] = a.checkpoint
    sim = Simulation.from_config(cfg)
    dx, B = sim.grid.dx, len(sim.members)
    n = max(1, round(a.interval / sim.dt))
    edges = np.arange(-a.behind, 10.0 + a.bin, a.bin)
    nb = len(edges) - 1
    x_cells = (np.arange(sim.grid.nx - 1) + 0.5) * dx
    x_nodes = np.arange(sim.grid.nx) * dx
    prof = {k: np.zeros((B, nb)) for k in ("elastic", "kinetic", "surface", "dissipation")}
    ahead = np.zeros(B)  # dissipation per unit advance beyond the table's right end
    Js, vs = [], []
    tx0, ty0 = sim.tip()
    t0, x_start = sim.t, tx0.copy()
    diss_start, counted = sim.state.dissipated.double().cpu().numpy().copy(), np.zeros(B)
    for _ in range(a.samples):
        off = sim.window_offset.copy()
        diss = advance_counting(sim, n)
        counted += diss.sum(axis=1)
        tx1, ty1 = sim.tip()
        dt_s = n * sim.dt
        vx, vy = (tx1 - tx0) / dt_s, (ty1 - ty0) / dt_s
        p = column_profiles(sim)
        for b in range(B):
            rel_c = x_cells - (tx1[b] - sim.window_offset[b])
            rel_n = x_nodes - (0.5 * (tx0[b] + tx1[b]) - off[b])  # the dissipation belongs to the mean tip
            for k in range(nb):
                sc = (rel_c >= edges[k]) & (rel_c < edges[k + 1])
                sn = (rel_n >= edges[k]) & (rel_n < edges[k + 1])
                for name in ("elastic", "kinetic", "surface"):
                    prof[name][b, k] += p[name][b][sc].mean() / GAMMA0 / a.samples if sc.any() else np.nan
                prof["dissipation"][b, k] += diss[b][sn].sum() / (tx1[b] - tx0[b]) / GAMMA0 / a.samples
            ahead[b] += diss[b][rel_n >= edges[-1]].sum() / (tx1[b] - tx0[b]) / GAMMA0 / a.samples
        Js.append(J_scan(sim, tx1, ty1, vx, vy))
        vs.append(np.hypot(vx, vy) / sim.beta)
        tx0, ty0 = tx1, ty1
    Js, vs = np.array(Js), np.array(vs)
    # what the state counts as dissipated beyond 2D: the kinetic energy the void quench removes
    quench = (sim.state.dissipated.double().cpu().numpy() - diss_start - counted) / (tx1 - x_start) / GAMMA0
    for b, mb in enumerate(sim.members):
        print(f"\nmember {b}: G0/Gamma0 = {mb.G0_over_Gamma0}, ell0/xi = {mb.ell0_over_xi}, t = {t0:.1f} to "
              f"{sim.t:.1f} tau, v = {vs[:, b].mean():.4f} +- {vs[:, b].std():.4f} c_s")
        print(f"{'x - x_tip [xi]':>15} {'elastic':>8} {'kinetic':>8} {'surface':>8} {'2D/adv':>8} {'2D from right':>13}")
        cum = np.cumsum(prof["dissipation"][b][::-1])[::-1]
        for k in range(nb):
            print(f"{edges[k]:7.1f} {edges[k + 1]:7.1f} {prof['elastic'][b, k]:8.3f} {prof['kinetic'][b, k]:8.3f} "
                  f"{prof['surface'][b, k]:8.3f} {prof['dissipation'][b, k]:8.3f} {cum[k]:13.3f}")
        for i, (L, h) in enumerate(rectangles(sim)):
            G = Js[:, i, b][np.isfinite(Js[:, i, b])]
            what = f"G = {G.mean():.3f} +- {G.std():.3f} Gamma_0" if len(G) else "does not fit in the grid"
            print(f"  J rectangle L = {L:4.1f} xi, h = {h:5.2f} xi: {what}")
        noise = prof["surface"][b, -1]
        far = prof["surface"][b, :3].mean() - noise
        d_tot = prof["dissipation"][b].sum()
        print(f"  per unit advance: G0 = {mb.G0_over_Gamma0:.3f}; surface energy kept far behind {far:.3f} (above the "
              f"noise's {noise:.3f} ahead); dissipation 2D {d_tot:.3f} in the table, {ahead[b]:.3f} further ahead "
              f"(the quenched noise relaxing: it enters with {noise:.3f}); void quench {quench[b]:.3f}; rest (the wake's "
              f"waves and strain, and the growth of the field while not steady) "
              f"{mb.G0_over_Gamma0 - far - d_tot - quench[b]:.3f} Gamma_0")
    if a.plot:
        plot_tip(sim, a.plot, a.behind)
        print(f"wrote {a.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
