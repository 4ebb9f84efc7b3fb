"""The world as a layer peer: plays a scenario on the mission clock.

Submissions and cancellations go to the user layer's ``srv/user`` (role
``below``) like any client's, asked without waiting (the answer comes back to
the main loop, so a slow answer delays no other event);
world changes are published on ``data/world`` (role ``world``) for the
simulated robot.  An event is played when its mission time comes (late by at
most one tick); every answer is logged.  It listens to nothing.  A world
started after the mission began (the launcher restarted it) goes on from
then: the earlier events were the previous world's, and submitting them again
would make duplicate tasks.
"""

from __future__ import annotations

import functools
import logging
import sys
import time
from typing import Annotated, Any

import msgspec

from opportune.layer import Layer, LayerConfig, Link, asks, publishes, run_layer, watches
from opportune.schemas import topics
from opportune.schemas.common import Error
from opportune.schemas.requests import Accepted, Cancel, Rejected, Submit

from .core import ScenarioPlayer
from .scenario import Cancellation, Change, Submission, find_scenario

log = logging.getLogger("opportune.world")


# its roles, typed by their topics: mypy checks its requests and changes against them
USER = asks(topics.USER_SERVICE)  # below: submit and cancel, as a client would
CHANGES = publishes(topics.WORLD)  # world: the scenario's changes, for the simulated robot


class WorldConfig(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    scenario: str  # a built-in name (deploy/scenarios/<name>.toml) or a path
    user_timeout_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 5.0
    ROLES = {"below": USER, "below_alive": watches("user"), "world": CHANGES}


class WorldPeer(Layer):
    Config = WorldConfig

    def __init__(self, link: Link, config: WorldConfig) -> None:
        super().__init__(link, config)
        self.rt = link.rt
        scenario = find_scenario(config.scenario)
        self.player = ScenarioPlayer(scenario)
        log.info(
            "scenario %s: %d events, %d requests", scenario.source, len(scenario.events), scenario.requests
        )
        self.done_logged = False
        self.started_wall = time.time()  # before the mission began, unless this is a restart

    def start(self, now: float) -> None:
        """Started after the mission began (the launcher restarted it): go on from
        when this process started, not from the scenario's beginning, so no
        request is submitted twice."""
        clock = self.rt.clock
        if clock is None or clock.epoch >= self.started_wall:
            return  # the mission began after this process: a first start
        started_s = clock.now(self.started_wall)
        skipped = self.player.resume(started_s)
        log.warning(
            "started at mission time %.0f s, after the mission began: %d earlier events were the previous "
            "world's and are not played again (cancels of its submissions cannot name their tasks)",
            started_s,
            len(skipped),
        )

    def tick(self, now: float) -> None:
        for event in self.player.due(now):
            late = now - event.at_s
            if late > 30:
                log.warning("event at %d s played %.0f s late", event.at_s, late)
            match event:
                case Submission(name=name, request=request):
                    self.link.ask(USER, Submit(request=request), self.config.user_timeout_s,
                                  functools.partial(self._submitted, name))  # fmt: skip
                case Cancellation(name=name, reason=reason):
                    task_id = self.player.task_ids.get(name)
                    if task_id is None:
                        log.warning("cancel %s: it was never accepted", name)
                        continue
                    self.link.ask(USER, Cancel(task_id=task_id, reason=reason), self.config.user_timeout_s,
                                  functools.partial(_cancelled, name, task_id))  # fmt: skip
                case Change(change=change):
                    log.info("world change: %s", change)
                    self.link.publish(CHANGES, change)
        if self.player.finished and not self.done_logged:
            self.done_logged = True
            log.info("scenario played to the end")

    def _submitted(self, name: str, reply: Any) -> None:
        if isinstance(reply, Accepted):
            self.player.task_ids[name] = reply.task_id
            log.info("submitted %s: accepted as %s", name, reply.task_id)
        else:
            log.info("submitted %s: rejected: %s", name, _said(reply))


def _cancelled(name: str, task_id: str, reply: Any) -> None:
    log.info("cancel %s (%s): %s", name, task_id, _said(reply))


def _said(reply: Any) -> str:
    if isinstance(reply, Rejected):
        return "; ".join(f"{e.where}: {e.detail} [{e.code}]" for e in reply.errors)
    if isinstance(reply, Error):
        return f"{reply.where}: {reply.detail} [{reply.code}]"
    return type(reply).__name__


def main(argv: list[str] | None = None) -> int:
    return run_layer(argv, WorldPeer, "world")


if __name__ == "__main__":
    sys.exit(main())
