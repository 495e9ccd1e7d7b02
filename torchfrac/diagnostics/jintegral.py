"""The J-integral of the paper (Methods): the energy flux into a contour that moves with the crack tip.

    J = oint_C [ (U + T) (V . n) + s_ij (du_i/dt) n_j ] dC,      G = J / |V|

with U = g(phi) e_strain the elastic energy density, T = rho f(phi) |du/dt|^2 / 2 the kinetic one,
s = g dW/dF the (degraded) first Piola-Kirchhoff stress, n the outward normal and V the tip velocity
(the paper writes V = (v, 0); the contour moves with the tip in x and y, so V . n is used). The
steady-state (crack-frame) form replaces du_i/dt by -(e . grad) u_i, e = V/|V|:

    G_steady = oint_C [ (U + T) (e . n) - s_ij n_j (e . grad) u_i ] dC,

which equals G for a crack in steady motion and is Rice's static J for a crack at rest (v -> 0,
where J/v is 0/0).

Discretisation (docs/numerics.md, "J-integral"): C is a rectangle through cell centres around the
tip, ``[x_tip - L, x_tip + L] x [y_tip - h, y_tip + h]`` snapped to the nearest cell centres;
each side is integrated by the trapezoidal rule over the cells it crosses (half weight at the
corners). Cell values are those of the discrete energy: U_c = (g_c + eta) <W>_c / (e_c/mu), the
stress the mean over the cell's four corner triangles times (g_c + eta)/(e_c/mu), du/dt and grad u
the means over the cell's nodes and edges, and T_c = (f_c + eta) <|du/dt|^2>_corners / (2 (e_c/mu)
beta^2), whose sum over cells is T_h. Units: energy densities in e_c, lengths in xi, so the parts
are in e_c xi (A, C) and e_c xi^2/tau (B); G in e_c xi (divide by Gamma_0 = 2.8663 e_c xi).

Where it may not be used: a contour that leaves the grid or touches the held rows, the rollers or
the window edge (parts are NaN then); a contour that cuts the dissipation zone (too small: the
flux then misses the dissipation inside it); and J/|V| for |V| -> 0 (use G_steady there).
"""

from __future__ import annotations

import numpy as np
import torch

from torchfrac.derived import energy_release_rate
from torchfrac.grid import cell_avg, edge_diff
from torchfrac.model import Model, _triangle_F, cell_weights, nodal_mass
from torchfrac.state import State


def cell_fields(model: Model, s: State) -> dict[str, torch.Tensor]:
    """Cell values ``[B, ny-1, nx-1]`` of the J integrand: U + T (e_c), stress s_ij (e_c), du/dt (xi/tau),
    grad u (1)."""
    E = edge_diff(s.u, model.st)
    F11, F12, F21, F22 = _triangle_F(E)
    W, P = model.material(F11, F12, F21, F22, j_min=model.j_min, j_guard=model.j_guard)
    _, g_c, _ = cell_weights(model, s.phi)
    w = (g_c + model.residual) / model.ec
    M = nodal_mass(model, g_c)
    v = s.p / M
    v2 = cell_avg((v * v).sum(dim=1, keepdim=True), model.st)
    f_c = g_c + model.residual if model.mass == "degraded" else torch.ones_like(g_c)
    T = f_c * v2 / (2.0 * model.ec * model.beta**2)
    vc = cell_avg(v[:, 0:1], model.st), cell_avg(v[:, 1:2], model.st)

    def m(x):
        return x.mean(dim=1, keepdim=True)

    out = {"UT": w * m(W) + T, "s11": w * m(P[0]), "s12": w * m(P[1]), "s21": w * m(P[2]), "s22": w * m(P[3]),
           "vx": vc[0], "vy": vc[1], "dxux": m(F11) - 1.0, "dyux": m(F12), "dxuy": m(F21), "dyuy": m(F22) - 1.0}
    return {k: x[:, 0] for k, x in out.items()}


def contour_parts(model: Model, s: State, tip_x: torch.Tensor, tip_y: torch.Tensor, half_length: float,
                  half_height: float, cells: dict[str, torch.Tensor] | None = None) -> dict[str, torch.Tensor]:
    """The contour parts ``[B]`` (see :data:`torchfrac.derived.PARTS`) on the rectangle of half sizes ``half_length`` (in x)
    and ``half_height`` (in y, xi) centred on each member's tip (window frame, xi); NaN where the
    tip is NaN or the rectangle does not keep one cell off every edge of the grid. ``cells``: the state's
    :func:`cell_fields`, when already computed."""
    c = cell_fields(model, s) if cells is None else cells
    g, dx = model.grid, model.grid.dx
    B, ncy, ncx = c["UT"].shape
    dev, dt = c["UT"].device, c["UT"].dtype
    y0 = -0.5 * g.H
    tx = torch.nan_to_num(tip_x.to(dev, dt), nan=-1e30)
    ty = torch.nan_to_num(tip_y.to(dev, dt), nan=0.0)
    iL = torch.round((tx - half_length) / dx - 0.5)
    iR = torch.round((tx + half_length) / dx - 0.5)
    jB = torch.round((ty - half_height - y0) / dx - 0.5)
    jT = torch.round((ty + half_height - y0) / dx - 0.5)
    ok = (iL >= 1) & (iR <= ncx - 2) & (jB >= 1) & (jT <= ncy - 2) & (iR > iL) & (jT > jB) & torch.isfinite(tip_x.to(dev))
    i = torch.arange(ncx, device=dev, dtype=dt).view(1, 1, ncx)
    j = torch.arange(ncy, device=dev, dtype=dt).view(1, ncy, 1)

    def v(x):
        return x.view(B, 1, 1)

    in_x = (i >= v(iL)) & (i <= v(iR))
    in_y = (j >= v(jB)) & (j <= v(jT))
    end_x = torch.where((i == v(iL)) | (i == v(iR)), 0.5, 1.0)
    end_y = torch.where((j == v(jB)) | (j == v(jT)), 0.5, 1.0)
    # trapezoidal weights (xi) times the outward normal component, on the four sides
    nx_w = dx * in_y * end_y * (torch.where(i == v(iR), 1.0, 0.0) - torch.where(i == v(iL), 1.0, 0.0))
    ny_w = dx * in_x * end_x * (torch.where(j == v(jT), 1.0, 0.0) - torch.where(j == v(jB), 1.0, 0.0))

    def oint(fx, fy):  # oint (fx n_x + fy n_y) dC
        return (nx_w * fx + ny_w * fy).sum(dim=(1, 2))

    # traction components t_i = s_ij n_j: on x-sides s_i1, on y-sides s_i2
    parts = {
        "J_Ax": oint(c["UT"], 0.0 * c["UT"]),
        "J_Ay": oint(0.0 * c["UT"], c["UT"]),
        "J_B": oint(c["s11"] * c["vx"] + c["s21"] * c["vy"], c["s12"] * c["vx"] + c["s22"] * c["vy"]),
        "J_Cx": -oint(c["s11"] * c["dxux"] + c["s21"] * c["dxuy"], c["s12"] * c["dxux"] + c["s22"] * c["dxuy"]),
        "J_Cy": -oint(c["s11"] * c["dyux"] + c["s21"] * c["dyuy"], c["s12"] * c["dyux"] + c["s22"] * c["dyuy"]),
    }
    nan = torch.full((B,), float("nan"), device=dev, dtype=dt)
    return {k: torch.where(ok, x, nan) for k, x in parts.items()}


def G_on_rectangles(model: Model, s: State, tip_x, tip_y, vx, vy,
                    rectangles: list[tuple[float, float]]) -> np.ndarray:
    """G = J/|V| (e_c xi) ``[len(rectangles), B]`` on rectangles of (half length, half height) (xi) about
    each member's tip (window frame, xi), for tip velocities (vx, vy) (xi/tau): how J depends on the
    contour (NaN where a rectangle does not fit, see :func:`contour_parts`)."""
    tx = torch.as_tensor(np.asarray(tip_x, dtype=np.float64))
    ty = torch.as_tensor(np.asarray(tip_y, dtype=np.float64))
    cells = cell_fields(model, s)
    out = []
    for L, h in rectangles:
        parts = contour_parts(model, s, tx, ty, L, h, cells)
        G, _ = energy_release_rate({k: x.double().cpu().numpy() for k, x in parts.items()}, vx, vy)
        out.append(G)
    return np.array(out)
