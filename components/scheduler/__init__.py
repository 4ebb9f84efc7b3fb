"""The MIP scheduler: a pure function from a pool to a typed result.

``plan(subtasks, building, state, now_s, options) -> SolveReply``

The steps are separate and small:

- :mod:`.problem` -- discretize the pool into integer time units (``Problem``)
- :mod:`.checks`  -- the slides' checks before solving
- :mod:`.model`   -- build the Pyomo model (Opportune's formulation or the paper's)
- :mod:`.timing`  -- the earliest times of a fixed order (exact, with cool-downs)
- :mod:`.solve`   -- run HiGHS, map its outcome to a solution type, read the chain

No Zenoh, no clock, no environment: time is an argument.
"""

from . import solve
from .solve import plan, solve_request

__all__ = ["plan", "solve", "solve_request"]
