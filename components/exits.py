"""The ``opportune`` command's exit codes, one table for every subcommand (docs/errors.md).

======  =====================================================================
code    meaning
======  =====================================================================
0       success: a schedule (``solve``), a clean stop (``up``), a task
        scheduled (``submit``), accepted (``submit --no-wait``, ``cancel``)
1       it did not work out: no schedule found (``solve``), a peer failed
        (``up``), an endpoint it cannot listen on, a port taken (``up``,
        ``router``, ``dashboard --http``, ``foxglove --listen``), the submitted task was cancelled as its first decision
        or none came in time (``submit``), a replayed decision came out
        differently (``replay --check``)
2       bad input: the error names what and where; nothing happened
3       the deployment could not be reached: none is running here, or the
        peer to ask is not alive or did not answer (try again, or --connect)
4       the deployment refused the request: it says why (a rejected
        submission, a cancel of an unknown task)
130     interrupted (Ctrl-C)
======  =====================================================================
"""

from __future__ import annotations

from collections.abc import Iterable

from opportune.schemas.common import Error

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_NONE = EXIT_FAILED  # solve: no schedule found
EXIT_INPUT = 2
EXIT_UNREACHABLE = 3
EXIT_REFUSED = 4
EXIT_INTERRUPTED = 130

# Error codes that mean "nobody to ask" rather than "asked, and refused".
UNREACHABLE = frozenset(
    {
        "not_running",
        "no_answer",
        "unavailable",
    }
)


def refusal_code(errors: Iterable[Error]) -> int:
    """3 when every error says the deployment could not be reached, else 4."""
    codes = {e.code for e in errors}
    return EXIT_UNREACHABLE if codes and codes <= UNREACHABLE else EXIT_REFUSED
