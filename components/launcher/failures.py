"""What can go wrong in a launch: it does not start, or a running peer fails for good.

- :class:`LaunchError` -- the deployment did not start (a peer exited or was not
  ready in time, the port was taken, no mission clock came); raised by ``start``.
- :class:`PeerFailure` -- a peer of a running deployment failed and is not to be
  restarted (no restart policy, or past ``max_restarts``); returned by the
  supervisor's ``check``, never raised: the launcher then stops the deployment.
- :func:`stopped` -- how ``up`` and ``attach`` end: what the peers' exit codes say.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from opportune.components.errors import OpportuneError
from opportune.components.exits import EXIT_FAILED, EXIT_OK

TAIL_LINES = 30  # the lines of a peer's output a failure shows


class LaunchError(OpportuneError):
    """A peer failed to start (its output is in the message)."""


@dataclass(frozen=True)
class PeerFailure:
    """A peer that failed for good: which, what happened, and its last output."""

    peer: str  # its label: ``task``, or ``r1/task`` for a fleet robot's
    kind: str
    what: str  # "exited with code 1", "is gone (its liveliness token was dropped)", ...
    exit_code: int | None  # None: it still ran (its token dropped): its output says nothing of why
    not_restarted: str = ""  # why no restart, when the policy had one: " (restarted 3 times already: ...)"
    output: tuple[str, ...] = ()

    def __str__(self) -> str:
        if self.exit_code is None:
            return f"peer {self.peer} {self.what}{self.not_restarted}"
        return tail(self.peer, self.kind, self.what + self.not_restarted, self.output)


def tail(peer: str, kind: str, what: str, output: tuple[str, ...]) -> str:
    """``peer task (task) exited with code 2; its last output:`` and its last lines."""
    lines = "\n".join(f"    {line}" for line in output[-TAIL_LINES:]) or "    (no output)"
    return f"peer {peer} ({kind}) {what}; its last output:\n{lines}"


def stopped(codes: dict[str, int], failure: str | None) -> int:
    """Say how the peers stopped; the command's exit code (1 if any did not exit 0, or the run failed)."""
    bad = {name: code for name, code in codes.items() if code != 0}
    if bad:
        print("stopped, but " + ", ".join(f"{n} exited {c}" for n, c in bad.items()), file=sys.stderr)
    else:
        print(f"stopped {len(codes)} peers cleanly")
    return EXIT_FAILED if bad or failure else EXIT_OK
