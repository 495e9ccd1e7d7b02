"""Analysis of run datasets (xarray in, xarray out): no solver imports, so it reads anyone's ``run.nc``.

- :func:`fracture_energy`: Gamma(v) from the J-integral of accelerating cracks, binned in v;
- :func:`steady_fracture_energy`: Gamma(v_ss) = G0 from cracks that reached a steady speed.
"""

from torchfrac.analysis.fracture_energy import fracture_energy, steady_fracture_energy

__all__ = ["fracture_energy", "steady_fracture_energy"]
