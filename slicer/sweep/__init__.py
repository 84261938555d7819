"""Parameter sweeps over scene keys, in this process or on Dask (``dask.distributed``).

:func:`build_sweep` checks a specification (``--vary KEY=V1,V2,...`` over any
dotted scene key) and expands it into full scenes; :func:`run_sweep` renders
the combinations not already complete in an output folder and writes the
table and contact sheet; :func:`run_tasks` is the runner underneath, for any
grid of importable tasks. Usage and guarantees: ``docs/sweeps.md``.
"""

from .runner import Dep, Outcome, Task, connect, run_tasks
from .spec import Combination, SweepSpec, build_sweep, parse_vary
from .sweep import run_sweep

__all__ = ["build_sweep", "run_sweep", "run_tasks", "connect", "Task", "Dep", "Outcome",
           "SweepSpec", "Combination", "parse_vary"]
