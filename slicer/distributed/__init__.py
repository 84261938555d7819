"""One frame across many machines: z-region slabs on Dask workers, composited
with ``over`` (sort-last compositing without a depth sort). ``docs/distributed.md``."""

from .frame import cluster, mesh_source, render_distributed
from .slabs import plane_costs, split_slabs

__all__ = ["render_distributed", "cluster", "mesh_source", "plane_costs", "split_slabs"]
