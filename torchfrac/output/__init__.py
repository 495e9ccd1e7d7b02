"""Output of torchfrac runs: CF netCDF files, overview plots and text summaries.

This is the only part of torchfrac that imports xarray, netCDF4 and matplotlib.
"""

from torchfrac.output.netcdf import (
    STATUS_MEANINGS,
    RunRecord,
    build_dataset,
    write_netcdf,
)
from torchfrac.output.plot import plot_run
from torchfrac.output.summary import summary_table

__all__ = [
    "STATUS_MEANINGS",
    "RunRecord",
    "build_dataset",
    "plot_run",
    "summary_table",
    "write_netcdf",
]
