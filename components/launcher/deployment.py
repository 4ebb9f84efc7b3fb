"""Deployment files: which peers run, for which robot, at which clock speed.

::

    description = "..."
    robot = "demo"          # the key namespace opportune/<robot>/
    speed = 60              # mission seconds per real second
    port = 0                # the launcher's loopback port (peers connect to it); 0 picks a free one
    zenoh = "peer"          # deploy/zenoh/<name>.json5, or a path; "secure" or "password": docs/security.md
    client_zenoh = "client" # the profile clients of this deployment use (submit, cancel, status)
    credentials = ""        # a security profile's folder (opportune certs), relative to this file
    restart = "no"          # "on-failure": a peer that dies (or whose token drops) is started again
    max_restarts = 3        # ... at most this many times per peer, then the deployment fails
    restart_backoff_s = 0.5 # ... after this long, doubled at each restart of the same peer (at most 30 s)
    timezone = "Europe/Madrid"  # the building's time zone (IANA); default the machine's
    mission_start = "09:00" # the time of day mission time 0 stands for (or ISO 8601); default: when
                            # the mission clock starts, so at speed 1 times of day are the real clock's
    takeover = false        # may the simulation stand in for a navigation layer (move the robot when
                            # none is up, take a move over when it goes mid-move)?  Default: yes, unless
                            # the file runs a navigation layer of its own (a peer named "navigation",
                            # such as a real robot's ROS 2 bridge): then a move without it fails

    [[peers]]
    name = "scheduler"      # its liveliness token: alive/<name>; its identity under a security profile
    kind = "scheduler"      # scheduler, task, subtask, user, world
    config = { workers = 1 }   # the kind's own settings (see each peer's Config)
    restart = "on-failure"  # optional: this peer's own policy instead of the file's
    robot = "r1"            # optional: this peer's robot namespace instead of the file's (a fleet)
    host = "base"           # optional: the host it runs on (a [hosts.<name>] table; docs/multihost.md)

    [hosts.base]            # optional: the deployment spread over hosts, through a Zenoh router
    connect = ["tcp/10.0.0.1:7447"]  # the router(s) this host's launcher connects to
    listen = []             # more endpoints its launcher listens on (besides its loopback port)
    zenoh = "host"          # its launcher's profile: deploy/zenoh/host.json5 (a router for its peers)
    clock = true            # this host's launcher owns the mission clock (one host; default the first)

    [[peers]]                # a layer of your own, attached by the keys it serves (docs/layers.md)
    name = "navigation"
    kind = "layer"
    module = "opportune.components.navigation.peer"   # run as python -m MODULE; its Config is the config type
                                                      # (any kind may name one: its own module instead)
    keys = { above = "data/nav/goal", up = "data/nav/pose" }  # role -> key, under opportune/<robot>/

    [demo]                   # optional: what `opportune demo --deployment THIS` adds to the file
    speed = 60               # its clock speed instead of the file's
    peers = [ { name = "world", kind = "world", config = { scenario = "demo" } } ]   # more peers
    config = { navigation = { publish_clock = true } }   # settings laid over peers' configs, by name

A fleet (docs/fleet.md) lists the peers of several robots in one file, each
with its ``robot``; a peer's name is then unique within its robot, and the
launcher calls it ``<robot>/<name>``.  ``--robot`` renames the file's own
namespace (the fleet's), not the robots'.

Each peer's config is checked before anything starts: a typo stops the launch
with the file and the field; so do a robot's start that is no location of its
map and a world's scenario that does not load or names a location its robot's
map lacks.

A crashed peer is noticed within milliseconds (its liveliness token's DELETE,
or its exit); a frozen one only when its token's lease runs out, about 10 s
with Zenoh's default ``transport/link/tx/lease`` (a profile can shorten it).
A restarted peer does not change ``opportune up``'s exit code; one that runs
out of restarts fails the deployment (exit 1), as any failure without the policy.
"""

from __future__ import annotations

from pathlib import Path

import msgspec

from opportune.components.domain.files import convert, is_path, read_toml, resolve
from opportune.components.errors import InputError
from opportune.components.runtime.config import PeerConfig, convert_config
from opportune.components.runtime.timeofday import MissionDay, local_zone_name, mission_day
from opportune.schemas.common import Error

from .robots import expand, with_count
from .spec import (
    MODULES,
    DemoSpec,
    DeploymentError,
    DeploymentFile,
    HostSpec,
    Kind,
    PeerSpec,
    Restart,
    RobotTemplate,
    takeover_of,
    with_demo,
)

# the file's types live in spec.py (robots.py needs them, and this module needs robots.py);
# the rest of the launcher imports them from here, with what reads a file
__all__ = [
    "MODULES", "DemoSpec", "Deployment", "DeploymentError", "DeploymentFile", "HostSpec", "Kind", "PeerSpec",
    "Restart", "RobotTemplate", "find_deployment", "load_deployment", "takeover_of", "with_demo",
]  # fmt: skip


class Deployment(msgspec.Struct, frozen=True, kw_only=True):
    source: str
    file: DeploymentFile
    builtin: bool = False  # a file shipped in the package, named by its name (``office-secure``)

    @property
    def robot(self) -> str:
        return self.file.robot

    def peers_on(self, host: str | None) -> list[PeerSpec]:
        """The peers one launcher starts: a host's, or (None) every peer of the file."""
        return [p for p in self.file.peers if host is None or p.host == host]

    @property
    def clock_host(self) -> str | None:
        """The host whose launcher owns the mission clock (None: a file without hosts)."""
        owners = [name for name, h in self.file.hosts.items() if h.clock]
        return owners[0] if owners else next(iter(self.file.hosts), None)

    @property
    def name(self) -> str:
        """What people call it: the file's stem (``office`` for deploy/office.toml)."""
        return Path(self.source).stem

    def day(self, epoch: float, speed: float) -> MissionDay:
        """Its times of day, once the mission clock has started at ``epoch``."""
        return mission_day(epoch, speed, self.file.timezone, self.file.mission_start)

    def restart_policy(self, peer: PeerSpec) -> Restart:
        return peer.restart or self.file.restart

    def credentials(self, override: str | None = None) -> str:
        """The credentials folder: ``override`` (--credentials) as given, else the file's, relative to it.

        A built-in deployment's file lives inside the installed package, where
        nobody writes credentials: its relative folder is read as the working
        directory's ``deploy/<folder>``, where the quick start's ``opportune
        certs deploy/credentials`` puts them (in a source checkout run from its
        root, the same folder as beside the file, which is still used when only
        it exists).  A folder that is missing is named by the error that follows."""
        if override:
            return str(Path(override).expanduser().resolve())
        if not self.file.credentials:
            return ""
        path = Path(self.file.credentials).expanduser()
        if path.is_absolute():
            return str(path.resolve())
        beside = Path(self.source).parent / path
        if self.builtin:
            here = Path.cwd() / "deploy" / path
            return str((here if here.exists() or not beside.exists() else beside).resolve())
        return str(beside.resolve())


CONFIG_TYPES: dict[str, str] = {
    "scheduler": "SchedulerConfig",
    "task": "TaskConfig",
    "subtask": "SubtaskConfig",
    "user": "UserConfig",
    "world": "WorldConfig",
    "recorder": "RecorderConfig",
    "fleet": "FleetConfig",
}


def config_type(kind: str, module: str = "") -> type[PeerConfig]:
    """The peer's config Struct: a named module's ``Config``, else the built-in module's."""
    import importlib

    if module:
        return importlib.import_module(module).Config
    return getattr(importlib.import_module(MODULES[kind]), CONFIG_TYPES[kind])


def _layer_errors(p: PeerSpec, where: str) -> list[Error]:
    """A ``kind = "layer"`` entry names a module that runs as a layer (so may any
    other kind: a real robot's own subtask layer, say, in place of the simulated one)."""
    import importlib

    if not p.module:
        if p.kind != "layer":
            return []
        return [Error(code="no_module", detail="a layer names its module (python.module.path)", where=where)]
    try:
        module = importlib.import_module(p.module)
    except ImportError as exc:
        return [Error(code="unknown_module", detail=f"cannot import {p.module}: {exc}", where=where)]
    config = getattr(module, "Config", None)
    if not (isinstance(config, type) and issubclass(config, PeerConfig)):
        detail = (
            f"{p.module} has no Config (a PeerConfig subclass, e.g. a LayerConfig): is it a layer module?"
        )
        return [Error(code="not_a_layer", detail=detail, where=where)]
    # A module that needs what an extra brings says what is missing (components/ros2: rclpy)
    unavailable = getattr(module, "unavailable", None)
    why = unavailable() if callable(unavailable) else None
    if why:
        return [Error(code="missing_extra", detail=str(why), where=where)]
    return []


def load_deployment(path: Path, robots: int | None = None, demo: bool = False) -> Deployment:
    """Read and check a deployment file; ``robots`` replaces its ``[robots]``
    template's names by that many (``<prefix>1`` ..), as ``bench fleet --robots`` does;
    ``demo``: the file as ``opportune demo`` runs it (its ``[demo]`` table applied)."""
    where = str(path)
    data = read_toml(path, DeploymentError)
    if robots is not None:
        data = with_count(data, robots, where)
    spec = convert(data, DeploymentFile, where, DeploymentError)
    if demo:
        spec = with_demo(spec, where)
    # A peer that names the file's own robot is one of the file's peers, named as
    # they are (and renamed with them by --robot): not a peer of another robot.
    own = [msgspec.structs.replace(p, robot=None) if p.robot == spec.robot else p for p in spec.peers]
    placed, errors = expand(msgspec.structs.replace(spec, peers=own), where)
    seen: set[str] = set()
    for p, place in placed:
        if p.label in seen:
            errors.append(
                Error(code="duplicate_peer", detail=f"peer name {p.label!r} used twice", where=place)
            )
        seen.add(p.label)
        errors += _layer_errors(p, f"{place}.module")
    if not placed and not errors:
        errors.append(Error(code="no_peers", detail="a deployment lists at least one peer", where=f"{where}, peers"))
    errors += _host_errors(spec, placed, where)
    errors += _profile_errors(spec, where)
    errors += _day_errors(spec, where)
    data_files: dict[tuple[str, str], list[Error]] = {}  # each map or catalog checked once
    for p, place in placed:
        errors += _data_file_errors(p, path, f"{place}.config", data_files)
        errors += _pose_table_errors(p, path, f"{place}.config")
    if errors:
        raise DeploymentError(errors)
    # A world's scenario path is relative to the deployment file.
    peers = []
    if spec.record and not any(p.kind == "recorder" for p, _ in placed):
        # first up, last down: records it all; on the clock's host when there are hosts
        clock = next((n for n, h in spec.hosts.items() if h.clock), next(iter(spec.hosts), None))
        placed.insert(0, (PeerSpec(name="recorder", kind="recorder", host=clock), f"{where}, record"))
    takeover = takeover_of(spec)
    for p, _ in placed:
        cfg = dict(p.config)
        if p.kind == "subtask" and not p.module:
            cfg.setdefault("takeover", takeover)
        if p.kind in ("recorder", "task"):  # names the recording, the journal
            cfg.setdefault("deployment", _named(path))
        if p.kind == "recorder" and spec.recording is not None and not p.module:
            own = cfg.get("limits", {})  # not a table: left for the check below to name
            if isinstance(own, dict):
                cfg["limits"] = {**msgspec.to_builtins(spec.recording), **own}
        if p.kind == "world" and str(cfg.get("scenario", "")).endswith(".toml"):
            cfg["scenario"] = str(resolve(cfg["scenario"], "scenarios", path))
        for key in (*_DATA_FILES, "poses"):  # a data file's path is relative to the deployment file, as a scenario's
            if isinstance(cfg.get(key), str) and is_path(cfg[key]):
                cfg[key] = str(resolve(cfg[key], "", path))
        peers.append(msgspec.structs.replace(p, config=cfg))  # every field kept (a peer's restart too)
    spec = msgspec.structs.replace(spec, peers=peers)
    deployment = Deployment(source=where, file=spec)
    configs = []
    for p, (_, place) in zip(spec.peers, placed, strict=True):
        config = peer_config(deployment, p, hub=0, speed=spec.speed, where=f"{place}.config")  # checks it
        errors += _start_errors(config, f"{place}.config.start")
        configs.append((config, f"{place}.config.scenario"))
    errors += _scenario_errors(configs)
    if errors:
        raise DeploymentError(errors)
    return deployment


def check_scenarios(deployment: Deployment, where: str) -> None:
    """:func:`_scenario_errors` for a deployment changed after it was read (``demo --scenario``):
    ``where`` names what changed it."""
    configs = [(peer_config(deployment, p, hub=0, speed=deployment.file.speed), where) for p in deployment.file.peers]
    errors = _scenario_errors(configs)
    if errors:
        raise DeploymentError(errors)


def _scenario_errors(configs: list[tuple[PeerConfig, str]]) -> list[Error]:  # (a config, where its scenario is named)
    """A world's scenario must load, and its world changes name locations of its robot's map (the
    subtask layer's): said when the file is read, not by the world peer once the others run, nor by
    the subtask layer, which drops such a change mid-mission."""
    from opportune.components.domain.building import find_map
    from opportune.components.subtask.peer import SubtaskConfig
    from opportune.components.world.peer import WorldConfig
    from opportune.components.world.scenario import Change, find_scenario

    maps = {c.robot: c.map for c, _ in configs if isinstance(c, SubtaskConfig)}
    errors: list[Error] = []
    for config, place in configs:
        if not isinstance(config, WorldConfig):
            continue
        try:
            scenario = find_scenario(config.scenario)
        except InputError as exc:
            errors += [Error(code=e.code, detail=e.detail, where=f"{place}: {e.where}") for e in exc.errors]
            continue
        if config.robot not in maps:
            continue  # no simulated robot of this file: the layer below says what it knows
        building = find_map(maps[config.robot])
        known = {loc.name for loc in building.locations}
        for k, event in enumerate(scenario.events):  # one event a file entry, in order, once it loaded
            if not isinstance(event, Change):
                continue
            change = event.change
            for field in ("a", "b", "at", "location"):
                value = getattr(change, field, None)
                if isinstance(value, str) and value not in known:
                    errors.append(Error(
                        code="unknown_location",
                        detail=f"a {type(change).__name__} at mission {event.at_s} s names {value!r}, "
                        f"which is not a location of map {building.name}",
                        where=f"{place}: {scenario.source}, events[{k}].{field}",
                    ))  # fmt: skip
    return errors


def _start_errors(config: object, where: str) -> list[Error]:
    """Where the robot starts (a subtask or navigation layer's ``start``) must be a location of
    its map: said before anything starts, not by the peer once the others run."""
    from opportune.components.domain.building import find_map
    from opportune.components.navigation.peer import NavigationConfig
    from opportune.components.subtask.peer import SubtaskConfig

    if not isinstance(config, SubtaskConfig | NavigationConfig):  # a layer of one's own means what it says
        return []
    start, reference = config.start, config.map
    if start is None:  # a navigation layer attached under a running robot: the first goal says
        return []

    building = find_map(reference)  # a path made absolute above; its own errors were said already
    if start in {loc.name for loc in building.locations}:
        return []
    return [Error(code="unknown_location", detail=f"the robot starts at {start!r}, which is not a location of "
                  f"map {building.name}", where=where)]  # fmt: skip


_DATA_FILES = ("map", "catalog")  # the data files a peer's config may name


def _data_file_errors(
    peer: PeerSpec, path: Path, where: str, seen: dict[tuple[str, str], list[Error]]
) -> list[Error]:
    """A map or catalog a peer's config names must load: an error names the field
    (``peers[2].config.map``) and the file as given, before anything starts."""
    from opportune.components.domain.building import find_map
    from opportune.components.domain.catalog import find_catalog

    errors: list[Error] = []
    for key in _DATA_FILES:
        reference = peer.config.get(key)
        if not isinstance(reference, str):
            continue  # the config's own check says what a non-string is
        if (key, reference) not in seen:
            find = find_map if key == "map" else find_catalog
            try:
                find(reference, path)
                seen[key, reference] = []
            except InputError as exc:
                seen[key, reference] = exc.errors
        errors += [
            Error(code=e.code, detail=e.detail, where=f"{where}.{key}: {e.where}") for e in seen[key, reference]
        ]
    return errors


def _pose_table_errors(peer: PeerSpec, path: Path, where: str) -> list[Error]:
    """A pose table a peer's config names (a ROS 2 robot's, components/ros2) must load and fit
    its map: every location a pose, none too close (``peers[1].config.poses: ...``)."""
    reference = peer.config.get("poses")
    if not isinstance(reference, str):
        return []
    from opportune.components.domain.building import find_map
    from opportune.components.ros2.poses import find_poses

    try:
        building = find_map(str(peer.config.get("map", "office")), path)
    except InputError:
        return []  # the map's own error is said already
    try:
        find_poses(reference, building, path)
    except InputError as exc:
        return [Error(code=e.code, detail=e.detail, where=f"{where}.poses: {e.where}") for e in exc.errors]
    return []


def _profile_errors(spec: DeploymentFile, where: str) -> list[Error]:
    """Every Zenoh profile the file names must parse; an error names the field and
    quotes nothing of the file it names (runtime/session.py)."""
    from opportune.components.runtime.session import check_profile

    named = [("zenoh", spec.zenoh), ("client_zenoh", spec.client_zenoh)]
    named += [(f"hosts.{name}.zenoh", host.zenoh) for name, host in spec.hosts.items()]
    errors = []
    for field, reference in named:
        error = check_profile(reference)
        if error is not None:
            errors.append(Error(code=error.code, detail=error.detail, where=f"{where}, {field}: {error.where}"))
    return errors


def _host_errors(spec: DeploymentFile, placed: list[tuple[PeerSpec, str]], where: str) -> list[Error]:
    """With a [hosts] table every peer names one of its hosts, and one host at most owns the clock."""
    errors: list[Error] = []
    for p, place in placed:
        if p.host is not None and p.host not in spec.hosts:
            known = ", ".join(sorted(spec.hosts)) or "none: add a [hosts.<name>] table"
            errors.append(
                Error(
                    code="unknown_host",
                    detail=f"peer {p.label!r} runs on host {p.host!r}, which is not in [hosts] ({known})",
                    where=f"{place}.host",
                )
            )
        elif p.host is None and spec.hosts:
            errors.append(
                Error(
                    code="missing_host",
                    detail=f"peer {p.label!r} names no host, but the file spreads its peers over [hosts]",
                    where=place,
                )
            )
    owners = sorted(n for n, h in spec.hosts.items() if h.clock)
    if len(owners) > 1:
        errors.append(
            Error(
                code="two_clocks",
                detail=f"hosts {', '.join(owners)} each say clock = true; one host owns the mission clock",
                where=f"{where}, hosts",
            )
        )
    return errors


def _named(path: Path) -> str:
    """How a recording and a journal name the deployment: a built-in by its name (no
    path of the machine it ran on), a file of one's own by the path as given."""
    from opportune.components.domain.files import builtin

    try:
        if path.resolve().parent == builtin("").resolve():
            return path.stem
    except OSError:
        pass
    return str(path)


def _day_errors(spec: DeploymentFile, where: str) -> list[Error]:
    from opportune.components.runtime.timeofday import TimeError, check_mission_start, zone

    errors: list[Error] = []
    if spec.timezone:
        try:
            zone(spec.timezone)
        except TimeError as exc:
            errors.append(Error(code="unknown_timezone", detail=str(exc), where=f"{where}, timezone"))
    if spec.mission_start and (why := check_mission_start(spec.mission_start)):
        errors.append(Error(code="bad_time", detail=why, where=f"{where}, mission_start"))
    return errors


def attachable(deployment: Deployment) -> list[Deployment]:
    """The deployments of the files a deployment names as ``attachable`` (relative to it, or built in)."""
    found = []
    for reference in deployment.file.attachable:
        path = Path(reference)
        if reference.endswith(".toml") and not path.is_absolute():
            path = Path(deployment.source).parent / path
        found.append(load_deployment(path) if reference.endswith(".toml") else find_deployment(reference))
    return found


def find_deployment(reference: str, robots: int | None = None, demo: bool = False) -> Deployment:
    """A path, or a built-in name (``demo`` is deploy/demo.toml of the installed package);
    ``robots``: that many robots of its ``[robots]`` template; ``demo``: with its ``[demo]``
    table applied (load_deployment)."""
    if reference.endswith(".toml") or "/" in reference:
        return load_deployment(Path(reference), robots, demo)
    from opportune.components.domain.files import builtin_named

    return msgspec.structs.replace(load_deployment(builtin_named("", reference), robots, demo), builtin=True)


def peer_config(
    deployment: Deployment,
    peer: PeerSpec,
    *,
    hub: int,
    speed: float,
    robot: str | None = None,
    where: str = "",
    scheme: str = "tcp",
    credentials: str = "",
    access_control: str = "",
) -> PeerConfig:
    """The full config of one peer: the file's settings plus what the launcher decides.

    ``scheme`` is the profile's locator scheme (tcp, tls); ``credentials`` the
    folder of a security profile, in which the peer's name is its identity."""
    data = {
        **peer.config,
        **({"keys": {**peer.config.get("keys", {}), **peer.keys}} if peer.keys else {}),
        "robot": peer.robot or robot or deployment.robot,
        "name": peer.name,
        "zenoh": deployment.file.zenoh,
        "listen": [f"{scheme}/127.0.0.1:0"],
        "connect": [f"{scheme}/127.0.0.1:{hub}"] if hub else [],
        "speed": speed,
        "watch_parent": True,
        "credentials": credentials,
        "timezone": deployment.file.timezone or local_zone_name(),
        "mission_start": deployment.file.mission_start,
        "access_control": access_control,
    }
    return convert_config(
        data, config_type(peer.kind, peer.module), where or f"{deployment.source}, peer {peer.name}"
    )
