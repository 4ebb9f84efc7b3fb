"""Every error Opportune raises derives from :class:`OpportuneError`::

    OpportuneError
    +-- InputError          bad input: a file, a request, a payload (exit code 2)
    |   +-- MapError        unknown location, bad edge, disconnected map
    |   +-- CatalogError    unknown task type, missing or unknown parameter
    |   +-- PoolError       a malformed pool file
    |   +-- Unreachable     no deployment to talk to: none runs here, or none answered (exit code 3)
    +-- SolverError         the solver could not run (reported, never raised past the scheduler)

An :class:`InputError` carries the :class:`~opportune.schemas.common.Error`
records that a reply sends back: what was wrong, and where.
"""

from __future__ import annotations

from opportune.schemas.common import Error


class OpportuneError(Exception):
    """Base of every Opportune error."""


class InputError(OpportuneError):
    def __init__(self, errors: list[Error] | Error) -> None:
        self.errors = [errors] if isinstance(errors, Error) else list(errors)
        super().__init__("; ".join(_line(e) for e in self.errors))


class MapError(InputError):
    pass


class CatalogError(InputError):
    pass


class PoolError(InputError):
    pass


class Unreachable(InputError):
    """No deployment to talk to: nothing runs here, nothing accepted the connection, or nothing
    answered (exit code 3, not 2: the input may be right and the deployment down)."""


class SolverError(OpportuneError):
    pass


def _line(e: Error) -> str:
    return f"{e.where}: {e.detail} [{e.code}]" if e.where else f"{e.detail} [{e.code}]"
