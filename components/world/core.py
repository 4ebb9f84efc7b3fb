"""Which scenario events are due: the world's pure core."""

from __future__ import annotations

from .scenario import Event, Scenario


class ScenarioPlayer:
    def __init__(self, scenario: Scenario) -> None:
        self.events = list(scenario.events)
        self.next = 0
        self.task_ids: dict[str, str] = {}  # submit event name -> the task id it got

    def due(self, now: float) -> list[Event]:
        """The events whose time has come, in order; each is returned once."""
        out = []
        while self.next < len(self.events) and self.events[self.next].at_s <= now:
            out.append(self.events[self.next])
            self.next += 1
        return out

    def resume(self, started_s: float) -> list[Event]:
        """A world restarted mid-mission: the events due before it started were
        the previous world's to play (played, or lost with it), so they are not
        played again; returns them, to say so."""
        if self.next:
            return []
        return self.due(started_s)

    @property
    def finished(self) -> bool:
        return self.next >= len(self.events)
