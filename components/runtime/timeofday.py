"""Times of day beside mission times: what a person in the building means by "by 10:30".

A deployment runs in a time zone (its file's ``timezone``, else the machine's)
and its mission time 0 stands for one wall-clock moment, the *origin*:

- by default the moment the mission clock started (the epoch): at speed 1 a
  time of day is then the real clock's;
- or the time the file states as ``mission_start`` (``"09:00"``, on the day
  the deployment starts, or an ISO 8601 date and time), so that a demo at x60
  plays a morning from 09:00 whatever the real time is.

Mission time ``t`` (in mission seconds) is the time of day ``origin + t``: at
x60 the building's clock runs sixty times faster than the real one, and that
mapping is what :meth:`MissionDay.describe` states.

Pure: no clock is read here; "now" is always an argument.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from datetime import UTC, date, datetime, time, timedelta
from pathlib import Path
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError, available_timezones

from opportune.components.errors import OpportuneError

from .clock import format_mission

HALF_DAY_S = 12 * 3600


class TimeError(OpportuneError, ValueError):
    """A time or a window that cannot be read; the message says what was expected."""


def zone(name: str) -> ZoneInfo:
    """The IANA time zone ``name`` (``Europe/Madrid``, ``UTC``), or a TimeError naming close ones."""
    try:
        return ZoneInfo(name)
    except (ZoneInfoNotFoundError, ValueError):
        lowered = name.lower()
        close = sorted(z for z in available_timezones() if lowered in z.lower())[:8]
        hint = (
            f" (did you mean {', '.join(close)}?)"
            if close
            else " (an IANA name such as Europe/Madrid or UTC)"
        )
        raise TimeError(f"unknown time zone {name!r}{hint}") from None


def local_zone_name() -> str:
    """The machine's time zone as an IANA name: $TZ, else /etc/localtime's target, else UTC."""
    candidates = [os.environ.get("TZ", "").lstrip(":")]
    try:
        target = str(Path("/etc/localtime").resolve())
        candidates.append(target.split("zoneinfo/", 1)[1] if "zoneinfo/" in target else "")
    except OSError:
        pass
    for name in candidates:
        if name:
            try:
                ZoneInfo(name)
                return name
            except (ZoneInfoNotFoundError, ValueError):
                continue
    return "UTC"


@dataclass(frozen=True)
class MissionDay:
    """The mapping from mission seconds to the building's time of day."""

    origin: float  # POSIX time that mission time 0 stands for
    timezone: str  # IANA name
    speed: float = 1.0  # mission seconds per real second (only to state the mapping)
    stated: bool = False  # the origin was stated by the deployment (mission_start), not the epoch

    @property
    def tz(self) -> ZoneInfo:
        return zone(self.timezone)

    def at(self, mission_s: float) -> datetime:
        """The time of day (aware, in the deployment's zone) of mission time ``mission_s``."""
        return datetime.fromtimestamp(self.origin + mission_s, tz=self.tz)

    def mission_of(self, when: datetime) -> float:
        """The mission time of ``when`` (an aware datetime); negative before mission time 0."""
        return when.timestamp() - self.origin

    def clock(self, mission_s: float, seconds: bool = False) -> str:
        """``10:03`` (or ``10:03:07``), with the date when it is not the origin's day."""
        when = self.at(mission_s)
        text = when.strftime("%H:%M:%S" if seconds else "%H:%M")
        if when.date() != self.at(0).date():
            text = f"{when:%a %d %b} {text}"
        return text

    def both(self, mission_s: float) -> str:
        """A time said both ways: ``10:03 (mission 3:00)``."""
        return f"{self.clock(mission_s)} (mission {format_mission(mission_s)})"

    def describe(self) -> str:
        """The mapping, stated: mission 0:00 is 09:00:00 Europe/Madrid on Mon 15 Dec 2026; ..."""
        start = self.at(0)
        how = (
            "the real clock"
            if self.speed == 1 and not self.stated
            else f"x{self.speed:g}: a real second is {self.speed:g} mission seconds"
        )
        return f"mission 0:00 is {start:%H:%M:%S} {self.timezone} on {start:%a %d %b %Y}; {how}"


def say_time(mission_s: float, day: MissionDay | None) -> str:
    """``10:03 (mission 3:00)``, or ``mission 3:00`` when the time of day is not known."""
    if mission_s < 0:
        return (
            f"{day.clock(mission_s)} (before mission time 0)" if day is not None else "before mission time 0"
        )
    return day.both(mission_s) if day is not None else f"mission {format_mission(mission_s)}"


def say_span(start_s: float, end_s: float, day: MissionDay | None) -> str:
    """``10:05-10:12 (mission 5:00-12:00)``, or the mission times alone."""
    mission = f"{format_mission(start_s)}-{format_mission(end_s)}"
    if day is None:
        return f"mission {mission}"
    return f"{day.clock(start_s)}-{day.clock(end_s)} (mission {mission})"


def mission_day(epoch: float, speed: float, timezone: str = "", mission_start: str = "") -> MissionDay:
    """The deployment's day: ``timezone`` ("" the machine's), ``mission_start`` ("" the epoch)."""
    name = timezone or local_zone_name()
    tz = zone(name)
    if not mission_start:
        # whole seconds, so that a time of day is a whole mission second (t_s is one)
        return MissionDay(origin=float(math.floor(epoch)), timezone=name, speed=speed)
    started = datetime.fromtimestamp(epoch, tz=tz)
    when = read_time_of_day(mission_start)
    if isinstance(when, time):
        origin = datetime.combine(started.date(), when, tzinfo=tz)
    else:
        origin = when if when.tzinfo else when.replace(tzinfo=tz)
    return MissionDay(origin=origin.timestamp(), timezone=name, speed=speed, stated=True)


def check_mission_start(text: str) -> str | None:
    """None when ``text`` is a time of day or an ISO 8601 date and time, else why not."""
    try:
        read_time_of_day(text)
    except TimeError as exc:
        return str(exc)
    return None


_TIME_OF_DAY = re.compile(r"^(\d{1,2}):(\d{2})(?::(\d{2}))?$")
_RELATIVE = re.compile(r"^\+(\d+)(s|m|min|h|d)?$")
_WEEKDAYS = ("monday", "tuesday", "wednesday", "thursday", "friday", "saturday", "sunday")
_DAY_WORD = r"today|tomorrow|mon(?:day)?|tue(?:sday)?|wed(?:nesday)?|thu(?:rsday)?|fri(?:day)?|sat(?:urday)?|sun(?:day)?"
_T = r"\d{1,2}:\d{2}(?::\d{2})?"
# "tomorrow 09:00", "friday 18:30": a time of day on a named day
_ON_DAY = re.compile(rf"^({_DAY_WORD})\s+({_T})$", re.IGNORECASE)
_ON_DAY_SPAN = re.compile(rf"^({_DAY_WORD})\s+({_T})-({_T})$", re.IGNORECASE)
_SECONDS = re.compile(r"^\d+$")


def read_time_of_day(text: str) -> time | datetime:
    """``10:30`` / ``10:30:15`` (a time), or an ISO 8601 date and time (``2026-12-15T10:30+01:00``)."""
    text = text.strip()
    m = _TIME_OF_DAY.match(text)
    if m:
        h, mi, s = int(m.group(1)), int(m.group(2)), int(m.group(3) or 0)
        if h > 23 or mi > 59 or s > 59:
            raise TimeError(f"{text!r} is not a time of day (HH:MM, 00:00 to 23:59)")
        return time(h, mi, s)
    try:
        return datetime.fromisoformat(text.replace("Z", "+00:00") if text.endswith("Z") else text)
    except ValueError:
        raise TimeError(
            f"{text!r} is neither a time of day (10:30) nor an ISO 8601 date and time (2026-12-15T10:30)"
        ) from None


def local_time(on: date, when: time, tz: ZoneInfo) -> datetime:
    """``when`` on the day ``on`` in ``tz``, aware: across a daylight-saving change too.

    A time the clocks skip (02:30 on the night they go forward) is a :class:`TimeError`
    saying so; a time that happens twice (the night they go back) is its first."""
    candidate = datetime.combine(on, when, tzinfo=tz)
    back = candidate.astimezone(UTC).astimezone(tz)
    if back.replace(tzinfo=None) != candidate.replace(tzinfo=None):
        raise TimeError(
            f"{when:%H:%M} does not exist on {on:%a %d %b %Y} in {tz.key}: the clocks go forward "
            f"that night and skip it (it would be {back:%H:%M} {back:%Z}); give another time"
        )
    return candidate


def _named_day(word: str, today: date, when: time, now: datetime) -> date:
    """The date ``word`` names, said on ``today``: today, tomorrow, or the next such weekday
    (today's, if ``when`` is still to come today)."""
    word = word.lower()
    if word == "today":
        return today
    if word == "tomorrow":
        return today + timedelta(days=1)
    weekday = next(k for k, name in enumerate(_WEEKDAYS) if name.startswith(word[:3]))
    ahead = (weekday - today.weekday()) % 7
    if ahead == 0 and when <= now.time().replace(tzinfo=None):
        ahead = 7
    return today + timedelta(days=ahead)


def read_instant(text: str, now_s: float, day: MissionDay | None) -> float:
    """One end of a window, as mission seconds.

    ``+900`` (or ``+15m``, ``+2h``, ``+1d``: 24 hours): that long after now; ``900``:
    mission time 900 s; ``10:30``: the time of day nearest to now (within half a day
    either way, so ``01:00`` said at 23:00 is tomorrow's); ``tomorrow 09:00``, ``today
    18:00``, ``friday 09:00`` (the next Friday, today if 09:00 is still to come); an
    ISO 8601 date and time (``2026-12-16T09:00``, ``2026-12-16 09:00``, with or without
    an offset; without, in the deployment's zone).  Times of day need the deployment's
    day (``day``), and are read on the building's clock, whatever daylight-saving change
    falls between now and then."""
    text = text.strip()
    m = _RELATIVE.match(text)
    if m:
        scale = {"s": 1, None: 1, "m": 60, "min": 60, "h": 3600, "d": 86400}[m.group(2)]
        return now_s + int(m.group(1)) * scale
    if _SECONDS.match(text):
        return float(text)
    named = _ON_DAY.match(text)
    when = read_time_of_day(named.group(2) if named else text)
    if day is None:
        raise TimeError(
            f"{text!r} is a time of day, but the deployment's time of day is not known "
            "(no state file, no clock answer): give mission seconds (+0:+900)"
        )
    if isinstance(when, datetime):
        return day.mission_of(when if when.tzinfo else _zoned(when, day.tz))
    now = day.at(now_s)
    if named:
        return day.mission_of(local_time(_named_day(named.group(1), now.date(), when, now), when, day.tz))
    candidate = local_time(now.date(), when, day.tz)
    offset = day.mission_of(candidate) - now_s
    if offset > HALF_DAY_S:
        candidate = local_time(now.date() - timedelta(days=1), when, day.tz)
    elif offset <= -HALF_DAY_S:
        candidate = local_time(now.date() + timedelta(days=1), when, day.tz)
    return day.mission_of(candidate)


def _zoned(when: datetime, tz: ZoneInfo) -> datetime:
    """An ISO date and time without an offset, in the deployment's zone (checked as a time of day is)."""
    return local_time(when.date(), when.time(), tz)


def split_window(text: str) -> tuple[str, str]:
    """A window's two ends: ``A/B`` (ISO 8601 style), ``A:B`` (seconds, ``+0:+900``), ``A-B`` (``10:00-10:30``)."""
    text = text.strip()
    if "/" in text:
        a, _, b = text.partition("/")
        return a, b
    on_day = _ON_DAY_SPAN.match(text)
    if on_day:  # "tomorrow 09:00-10:30": both ends on that day
        return f"{on_day.group(1)} {on_day.group(2)}", f"{on_day.group(1)} {on_day.group(3)}"
    m = re.match(r"^(\+?\d+[a-z]*):(\+?\d+[a-z]*)$", text)
    if m:
        return m.group(1), m.group(2)
    m = re.match(r"^(\d{1,2}:\d{2}(?::\d{2})?|\+\d+[a-z]*)-(\d{1,2}:\d{2}(?::\d{2})?|\+\d+[a-z]*)$", text)
    if m:
        return m.group(1), m.group(2)
    raise TimeError(
        f"{text!r} is not a window: 10:00-10:30 (times of day), tomorrow 09:00-10:30 (on a named day), "
        "+0:+900 (seconds from now), 0:900 (mission seconds), or START/END (each any of these, or ISO 8601)"
    )


def read_window(text: str, now_s: float, day: MissionDay | None) -> tuple[int, int]:
    """The window ``text`` as (earliest start, latest end) in whole mission seconds.

    A start before mission time 0 is mission time 0; an end before its start
    (``23:00-01:00``, ``tomorrow 23:00-01:00``) is on the day after the start's, at that
    time on the building's clock (a night the clocks change is an hour shorter or longer)."""
    a, b = split_window(text)
    start = read_instant(a, now_s, day)
    end = read_instant(b, now_s, day)
    b_time = _ON_DAY.match(b.strip())
    b_text = b_time.group(2) if b_time else b.strip()
    if end <= start and day is not None and _TIME_OF_DAY.match(b_text):
        when = read_time_of_day(b_text)
        assert isinstance(when, time)
        end = day.mission_of(local_time(day.at(start).date() + timedelta(days=1), when, day.tz))
    return max(0, round(start)), round(end)


def read_deadline(text: str, now_s: float, day: MissionDay | None) -> tuple[int, int]:
    """``--by 10:30``: from now to then."""
    end = read_instant(text, now_s, day)
    return max(0, round(now_s)), round(end)


_MISSION_TOKEN = re.compile(r"\bmission (\d+:\d{2}(?::\d{2})?)")


def annotate(text: str, day: MissionDay | None) -> str:
    """Add the time of day after each ``mission h:mm:ss`` a reason names: ``mission 7:00 (10:07)``.

    Peers say absolute times as mission times (they know no time zone); a
    client that knows the deployment's day says them in the building's time too."""
    if day is None:
        return text

    def one(m: re.Match[str]) -> str:
        parts = [int(x) for x in m.group(1).split(":")]
        seconds = parts[0] * 60 + parts[1] if len(parts) == 2 else parts[0] * 3600 + parts[1] * 60 + parts[2]
        return f"{m.group(0)} ({day.clock(seconds)})"

    return _MISSION_TOKEN.sub(one, text)


def day_from_metadata(clock: dict[str, str]) -> MissionDay | None:
    """A recording's day, from the recorder's ``clock`` metadata (``epoch``, ``speed``,
    ``timezone``, ``origin``); None for a recording made before times of day were kept.

    The hook for whatever draws a recording (``opportune plot``, a dashboard): with
    it, a mission time is also said as the building's time of day."""
    if not clock.get("timezone") or not clock.get("origin"):
        return None
    try:
        zone(clock["timezone"])
        return MissionDay(
            origin=float(clock["origin"]), timezone=clock["timezone"], speed=float(clock.get("speed", 1))
        )
    except (TimeError, ValueError):
        return None
