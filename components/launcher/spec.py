"""A deployment file's schema: the types a file decodes to, strict, and the table of
built-in peer modules (deployment.py reads a file into these and checks it; robots.py
expands its robot template).  deployment.py's docstring shows a whole file."""

from __future__ import annotations

from typing import Annotated, Any, Literal

import msgspec

from opportune.components.errors import InputError
from opportune.components.recorder.bounds import Limits
from opportune.schemas.common import Error, Name, Text
from opportune.schemas.keys import CHUNK
from opportune.schemas.names import NAME_MAX

# A peer's name and a robot's are chunks of key expressions (opportune/<robot>/alive/<name>): no ':',
# which a Name allows (schemas/keys.py, chunk) and which stopped the launch, or the peer, with a traceback.
KeyName = Annotated[str, msgspec.Meta(min_length=1, max_length=NAME_MAX, pattern=CHUNK)]

Kind = Literal["scheduler", "task", "subtask", "user", "world", "recorder", "fleet", "layer"]

MODULES: dict[str, str] = {
    "scheduler": "opportune.components.scheduler.peer",
    "task": "opportune.components.task.peer",
    "subtask": "opportune.components.subtask.peer",
    "user": "opportune.components.user.peer",
    "world": "opportune.components.world.peer",
    "recorder": "opportune.components.recorder.peer",
    "fleet": "opportune.components.fleet.peer",
}


class DeploymentError(InputError):
    pass


Restart = Literal["no", "on-failure"]


class PeerSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    name: KeyName
    kind: Kind
    config: dict[str, Any] = {}
    restart: Restart | None = None  # None: the file's policy
    robot: KeyName | None = None  # None: the file's robot; else this peer belongs to that robot (a fleet)
    host: Name | None = None  # the [hosts.<name>] it runs on; None: a file without hosts
    # kind = "layer": the module to run (python -m MODULE), and for any layer
    # the key expressions it serves by role (components/layer, docs/layers.md).
    module: str = ""
    keys: dict[str, str] = {}

    @property
    def label(self) -> str:
        """How the launcher names the peer: ``<robot>/<name>`` when it has its own robot."""
        return f"{self.robot}/{self.name}" if self.robot else self.name

    def module_name(self) -> str:
        return self.module or MODULES[self.kind]


class HostSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """One machine of a deployment spread over hosts (docs/multihost.md)."""

    connect: list[str] = []  # the Zenoh router(s) its launcher connects to
    listen: list[str] = []  # more endpoints its launcher listens on, besides its loopback port
    zenoh: str = "host"  # its launcher's own profile: a router for the peers of the host
    clock: bool = False  # its launcher owns the mission clock: the others take its epoch


class RobotTemplate(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """``[robots]``: the same peers for each of several robots (a fleet; :mod:`.robots`)."""

    names: list[KeyName] = []  # the robots' namespaces; or count (and prefix): r1 .. rN
    count: Annotated[int, msgspec.Meta(ge=0, le=64)] = 0
    prefix: KeyName = "r"
    starts: list[Name] = []  # each robot's start (its subtask layer's), in order, cycled if shorter
    hosts: list[Name] = []  # each robot's host (docs/multihost.md), in order, cycled if shorter
    peers: list[PeerSpec] = []  # every robot's peers, as [[peers]] entries without a robot


class DemoSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """``[demo]``: how ``opportune demo --deployment FILE`` runs a file that is not a demo by itself
    (a real robot's, whose demo adds a simulated robot and the demo's scenario)."""

    speed: Annotated[float, msgspec.Meta(gt=0, le=100_000)] | None = None
    peers: list[PeerSpec] = []
    config: dict[Name, dict[str, Any]] = {}  # peer name -> settings over its config


class DeploymentFile(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    description: Text = ""
    robot: KeyName = "robot"
    speed: Annotated[float, msgspec.Meta(gt=0, le=100_000)] = 60.0
    port: Annotated[int, msgspec.Meta(ge=0, le=65535)] = 0
    zenoh: str = "peer"
    client_zenoh: str = "client"
    credentials: str = ""
    restart: Restart = "no"
    max_restarts: Annotated[int, msgspec.Meta(ge=0, le=1000)] = 3
    restart_backoff_s: Annotated[float, msgspec.Meta(ge=0, le=300)] = 0.5
    ready_timeout_s: Annotated[float, msgspec.Meta(gt=0, le=600)] = 60.0
    # Times of day (components/runtime/timeofday.py): the zone, and what mission time 0 stands for.
    timezone: str = ""  # an IANA name; "" the machine's
    mission_start: str = ""  # "09:00" or an ISO 8601 date and time; "" the moment the mission clock starts
    # A recorder peer joins unless the file lists its own or says record = false
    # (components/recorder; docs/recording.md).
    record: bool = True
    # The recorder's bounds (components/recorder/bounds.py): split by size and duration,
    # retention, the free-space floor, compression; a recorder listed with limits of its
    # own keeps those it names.
    recording: Limits | None = None
    peers: list[PeerSpec] = []
    robots: RobotTemplate | None = None  # expanded into peers when the file is loaded
    hosts: dict[Name, HostSpec] = {}
    # Files (paths relative to this one, or built-in names) whose peers may be attached
    # later (opportune attach): under a secure profile their rules are in the deployment's.
    attachable: list[str] = []
    # The simulation standing in for a navigation layer (SubtaskConfig.takeover); None: yes,
    # unless the file runs a navigation layer of its own (a peer named "navigation").
    takeover: bool | None = None
    demo: DemoSpec | None = None


def takeover_of(spec: DeploymentFile) -> bool:
    """Whether the file's subtask layers may simulate the moves of a navigation layer."""
    if spec.takeover is not None:
        return spec.takeover
    return not any(p.name == "navigation" for p in spec.peers)


def with_demo(spec: DeploymentFile, where: str) -> DeploymentFile:
    """The file as ``opportune demo`` runs it: its ``[demo]`` peers, settings and speed added."""
    demo = spec.demo
    if demo is None:
        return spec
    names = {p.name for p in spec.peers}
    unknown = sorted(set(demo.config) - names - {p.name for p in demo.peers})
    if unknown:
        raise DeploymentError(Error(code="unknown_peer", detail=f"[demo] config names no peer of the file: "
                                    f"{', '.join(unknown)}", where=f"{where}, demo.config"))  # fmt: skip
    peers = [msgspec.structs.replace(p, config={**p.config, **demo.config.get(p.name, {})})
             for p in [*spec.peers, *demo.peers]]  # fmt: skip
    # the takeover is the file's own, as `opportune up` runs it: the demo's simulated robot adds no simulation
    return msgspec.structs.replace(spec, peers=peers, speed=demo.speed or spec.speed, demo=None,
                                   takeover=takeover_of(spec))  # fmt: skip
