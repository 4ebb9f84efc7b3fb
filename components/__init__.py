"""Opportune's components: one folder per layer or role.

- :mod:`.domain`    -- the building map, the task catalog and pool files (pure)
- :mod:`.scheduler` -- the MIP scheduler: checks, model, solve (pure, no Zenoh)
- :mod:`.verify`    -- the independent validator and the exact oracle
- :mod:`.cli`       -- the ``opportune`` command
"""

__version__ = "0.3.0"
