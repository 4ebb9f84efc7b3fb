"""Every error Opportune raises past a module derives from :class:`OpportuneError`::

    OpportuneError          (schemas/common.py, so that the wire types' own error is one)
    +-- InputError          bad input: a file, a request, a payload (exit code 2)
    |   +-- MapError        unknown location, bad edge, disconnected map
    |   +-- CatalogError    unknown task type, missing or unknown parameter
    |   +-- PoolError       a malformed pool file
    |   +-- Unreachable     no deployment to talk to: none runs here, or none answered (exit code 3)
    |   +-- DeploymentError a deployment file that cannot be run (launcher/deployment.py)
    |   +-- ScenarioError   a scenario file (world/scenario.py)
    |   +-- PoseTableError  a ROS 2 robot's table of poses (ros2/poses.py)
    |   +-- RecordingError  a recording that cannot be read (replay/reading.py)
    |   +-- TsptwError      a TSPTW instance or tour that cannot be read (bench/tsptw.py)
    +-- DecodeError         a payload that is not the type it should be (schemas/codec.py; a ValueError too)
    +-- TimeError           a time of day or a window that cannot be read (runtime/timeofday.py; a ValueError too)
    +-- JournalError        a task journal that cannot be used (task/journal.py)
    |   +-- JournalWriteError  a save that did not reach the disk
    +-- LaunchError         a deployment that cannot start (launcher/failures.py)
    +-- ListenError         a listener that cannot listen (dashboard --http, foxglove --listen; exit code 1)

(A solver that cannot run is a reply, ``SolverError`` in schemas/solve.py, never
raised.)  Exceptions private to a module (``_Damaged`` in replay/reading.py, say)
are control flow caught where they are raised.  An :class:`InputError` carries the
:class:`~opportune.schemas.common.Error` records that a reply sends back: what was
wrong, and where.
"""

from __future__ import annotations

import os

from opportune.schemas.common import Error, OpportuneError

__all__ = [
    "CatalogError", "Error", "InputError", "ListenError", "MapError", "OpportuneError", "PoolError", "Unreachable",
    "cannot_listen",
]  # fmt: skip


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


class ListenError(OpportuneError):
    """A listener that cannot listen (its address taken, or not this machine's) or whose server did
    not start: exit code 1, as for a Zenoh endpoint that cannot be listened on (``opportune up``,
    ``router``), not 2: the address may be right and the port someone else's for now."""

    def __init__(self, error: Error) -> None:
        self.errors = [error]
        super().__init__(_line(error))


def _line(e: Error) -> str:
    return f"{e.where}: {e.detail} [{e.code}]" if e.where else f"{e.detail} [{e.code}]"


def cannot_listen(where: str, host: str, port: int, exc: OSError) -> ListenError:
    """A listener that cannot bind (``dashboard --http``, ``foxglove --listen``: a port taken, an
    address not this machine's), said in one line with the address and the system's reason:
    ``--http: cannot listen on 127.0.0.1:8470: Address already in use [http_port]`` (exit 1).
    Not the OSError's own text, which says the address again in the form of whoever bound it."""
    address = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
    reason = os.strerror(exc.errno) if isinstance(exc.errno, int) and exc.errno > 0 else exc.strerror or str(exc)
    return ListenError(Error(code="http_port", detail=f"cannot listen on {address}: {reason}", where=where))
