"""The security profiles with real peers: what an authorized client may do, and
what an outsider (no certificate, another CA's, an unknown name, a wrong
password) may not: submit tasks, command the robot, read its state.

Credentials are made per module in a temporary folder (never committed).  An
absence ("gets nothing") is judged against a positive control that runs at
the same time: the launcher's own session, which may read the state, must
have received several states while the outsider got none.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import msgspec
import pytest
import zenoh

from opportune.components.launcher.client import Client
from opportune.components.launcher.deployment import load_deployment
from opportune.components.launcher.launch import Launch
from opportune.components.runtime.session import wait_alive
from opportune.components.security.certs import make_credentials, make_leaf
from opportune.schemas import topics
from opportune.schemas.codec import decode, encode
from opportune.schemas.commands import StartSubtask
from opportune.schemas.requests import Accepted, Rejected, Submit
from opportune.schemas.status import TaskStatus
from opportune.schemas.task import Subtask, TaskRequest
from tests.conftest import ROOT, close_and_show

pytestmark = pytest.mark.slow  # every test here starts processes

LAYERS = ROOT / "tests" / "fixtures" / "layers.toml"
GOTO = TaskRequest(type="GoTo", owner="Grace", latest_end_s=9000, params={"room": "Lab"})
EVIL = StartSubtask(
    subtask=Subtask(
        id="evil.visit", task_id="evil", type="Visit", owner="Mallory", start_location="Lab",
        end_location="Lab", earliest_start_s=0, latest_end_s=9000, priority=1000, operation_s=60,
    ),
    t_s=0,
    expected_end_s=60,
)  # fmt: skip


@dataclass
class Counter:
    """Samples received by a callback subscriber, with a condition to wait on."""

    n: int = 0
    cond: threading.Condition = field(default_factory=threading.Condition)
    items: list[bytes] = field(default_factory=list)

    def __call__(self, sample: zenoh.Sample) -> None:
        with self.cond:
            self.n += 1
            self.items.append(sample.payload.to_bytes())
            self.cond.notify_all()

    def wait_more(self, k: int, timeout_s: float = 20.0) -> bool:
        with self.cond:
            target = self.n + k
            return self.cond.wait_for(lambda: self.n >= target, timeout=timeout_s)


@dataclass
class Secured:
    launch: Launch
    credentials: Path
    states: Counter  # the launcher's own view of data/state: the positive control
    recording: Path

    def output(self, peer: str) -> str:
        return "\n".join(next(p for p in self.launch.peers if p.name == peer).output)


@pytest.fixture(scope="module")
def credentials(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("credentials")
    make_credentials(folder)
    return folder


def _deploy(profile: str, credentials: Path, robot: str, tmp: Path) -> Iterator[Secured]:
    text = LAYERS.read_text().replace(
        "record = false", f'record = false\nzenoh = "{profile}"\ncredentials = "{credentials}"'
    )
    # a recorder of our own, to a file here: its subscriber spans the whole namespace
    text += f'\n[[peers]]\nname = "recorder"\nkind = "recorder"\nconfig = {{ file = "{tmp / "run.mcap"}", flush_s = 0.2 }}\n'
    path = tmp / f"{profile}.toml"
    path.write_text(text)
    launch = Launch(load_deployment(path), robot=robot, port=0, echo=None)
    try:
        launch.start()
        assert launch.session is not None
        # the rules let every peer say what it hears, and the launcher checked the whole mesh
        peers = {p.name for p in launch.peers}
        assert set(launch.heard) == peers and all(peers <= heard for heard in launch.heard.values()), launch.heard
        states = Counter()
        sub = launch.session.declare_subscriber(launch.keys.of(topics.STATE), states)
        assert states.wait_more(1), "the launcher (allowed to) sees no state"
        yield Secured(launch=launch, credentials=credentials, states=states, recording=tmp / "run.mcap")
        sub.undeclare()
    finally:
        close_and_show(launch)


@pytest.fixture(scope="module")
def secure(credentials: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Secured]:
    yield from _deploy("secure", credentials, "it-secure", tmp_path_factory.mktemp("secure"))


@pytest.fixture(scope="module")
def password(credentials: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Secured]:
    yield from _deploy("password", credentials, "it-password", tmp_path_factory.mktemp("password"))


def _submit_and_follow(d: Secured, profile: str) -> None:
    """An authorized client submits; the task is accepted and scheduled (statuses seen by the client)."""
    with Client(
        d.launch.robot, [d.launch.endpoint], 10, profile=profile, credentials=str(d.credentials)
    ) as c:
        assert c.session is not None
        statuses = Counter()
        sub = c.session.declare_subscriber(c.keys.of(topics.STATUS), statuses)
        assert c.wait_for("user")
        now = d.launch.clock.now_s() if d.launch.clock else 0
        request = msgspec.structs.replace(GOTO, earliest_start_s=now, latest_end_s=now + 9000)
        reply = c.submit(request)
        assert isinstance(reply, Accepted), reply

        def scheduled() -> bool:
            return any(
                decode(b, TaskStatus).state in ("scheduled", "running", "done") for b in statuses.items
            )

        while not scheduled():
            assert statuses.wait_more(1), f"no 'scheduled' status for {reply.task_id}: {statuses.items}"
        # it may not ask the task layer directly (a snapshot would bypass the user layer's checks)
        c.timeout_s = 1.5
        assert isinstance(c.snapshot(), Rejected)
        sub.undeclare()


@dataclass
class Attempt:
    """What one outside session got: tokens seen, answers, states, and whether its command ran."""

    saw_peers: bool
    answers: int
    states: int


def _attempt(d: Secured, conf: zenoh.Config, patience_s: float = 1.5) -> Attempt:
    """Try everything an intruder would, from one session, while the launcher watches the state.

    ``patience_s`` bounds each wait: an allowed session gets its answer as soon as
    it comes (give it time on a loaded machine); a refused one waits it out."""
    keys = d.launch.keys
    with zenoh.open(conf) as s:
        states = Counter()
        sub = s.declare_subscriber(keys.of(topics.STATE), states)
        saw = wait_alive(s, keys.alive("user"), patience_s)
        s.put(keys.of(topics.COMMAND), encode(EVIL))
        submit = Submit(request=GOTO)
        answers = len(
            [r for r in s.get(keys.of(topics.USER_SERVICE), payload=encode(submit), timeout=patience_s) if r.ok]
        )
        # the control: the launcher, allowed to, receives states meanwhile
        assert d.states.wait_more(5), "the deployment stopped publishing its state"
        sub.undeclare()
        return Attempt(saw_peers=saw, answers=answers, states=states.n)


def _outsider(d: Secured, *, cert: Path | None = None, usrpwd: dict | None = None) -> zenoh.Config:
    """A TLS client session to the deployment that trusts its CA and shows ``cert``
    (``<name>.pem`` and ``.key``; None: no certificate) and ``usrpwd`` (None: no password)."""
    conf = zenoh.Config()
    for key, value in {
        "mode": "peer",
        "scouting/multicast/enabled": False,
        "listen/endpoints": [],
        "connect/endpoints": [d.launch.endpoint],
        "transport/link/tls/root_ca_certificate": str(d.credentials / "ca.pem"),
        "transport/link/tls/enable_mtls": cert is not None,
    }.items():
        conf.insert_json5(key, json.dumps(value))
    if cert is not None:
        conf.insert_json5("transport/link/tls/connect_certificate", json.dumps(f"{cert}.pem"))
        conf.insert_json5("transport/link/tls/connect_private_key", json.dumps(f"{cert}.key"))
    if usrpwd is not None:
        conf.insert_json5("transport/auth/usrpwd", json.dumps(usrpwd))
    return conf


def test_secure_an_authorized_client_submits_and_follows_its_task(secure):
    _submit_and_follow(secure, "secure-client")


def test_secure_an_authorized_client_cannot_command_or_watch_the_robot(secure):
    got = _attempt(secure, _outsider(secure, cert=secure.credentials / "client"), patience_s=15)
    assert got.saw_peers and got.answers == 1  # it is a client: it may ask the user layer
    assert got.states == 0, "a client read the robot's state"
    assert "evil" not in secure.output("subtask"), "a client commanded the robot"


def test_secure_outsiders_get_nothing(secure, tmp_path):
    other = tmp_path / "other-ca"
    make_credentials(other, names=["client"])  # a certificate named right, from another CA
    real_ca = (_load(secure.credentials / "ca.pem"), _load_key(secure.credentials / "ca.key"))
    make_leaf(tmp_path, "mallory", real_ca)  # from the right CA, with a name the rules do not know
    cases = {
        "no certificate": (_outsider(secure), False),
        "another CA": (_outsider(secure, cert=other / "client"), False),
        "unknown name": (_outsider(secure, cert=tmp_path / "mallory"), True),  # connects, may do nothing
    }
    for what, (conf, connects) in cases.items():
        got = _attempt(secure, conf)
        assert got.answers == 0, f"{what}: a task could be submitted"
        assert got.states == 0, f"{what}: the robot's state could be read"
        if not connects:
            assert not got.saw_peers, f"{what}: a session was opened"
    assert "evil" not in secure.output("subtask"), "an outsider commanded the robot"


def test_secure_the_recorder_hears_every_layer(secure):
    """The recorder's subscriber (opportune/<robot>/**) is wider than any key a peer
    publishes: the rules must let every publisher hear of it, or it records only tokens."""
    from opportune.components.replay.reading import read_recording

    def recorded() -> set[str]:
        if not secure.recording.exists():
            return set()
        return {m.topic.rsplit("/", 1)[-1] for m in read_recording(secure.recording).messages}

    for _ in range(40):  # 200 states published meanwhile, each flush 0.2 s: plenty
        if {"state", "recorder"} <= recorded():
            return
        assert secure.states.wait_more(5), "the deployment stopped publishing its state"
    raise AssertionError(f"the recorder wrote only {recorded()}")


def test_password_an_authorized_client_submits_and_follows_its_task(password):
    _submit_and_follow(password, "password-client")


def test_password_wrong_or_missing_passwords_get_nothing(password):
    users = dict(line.split(":", 1) for line in (password.credentials / "users.txt").read_text().splitlines())
    client = {"user": "client", "password": users["client"]}
    right = _attempt(password, _outsider(password, usrpwd=client), patience_s=15)
    assert right.saw_peers and right.answers == 1 and right.states == 0  # a client: statuses only
    cases = {
        "wrong password": {"user": "client", "password": "guess"},
        "unknown user": {"user": "mallory", "password": users["client"]},
        "no password": None,
    }
    for what, usrpwd in cases.items():
        got = _attempt(password, _outsider(password, usrpwd=usrpwd))
        assert (got.saw_peers, got.answers, got.states) == (False, 0, 0), f"{what}: {got}"
    assert "evil" not in password.output("subtask"), "a client commanded the robot"


def _load(path: Path):  # noqa: ANN202
    from cryptography import x509

    return x509.load_pem_x509_certificate(path.read_bytes())


def _load_key(path: Path):  # noqa: ANN202
    from cryptography.hazmat.primitives import serialization

    return serialization.load_pem_private_key(path.read_bytes(), password=None)


def test_secure_a_remapped_roles_keys_are_secured_by_the_deployments_own_rules(credentials, tmp_path):
    """The robot's state moved to data/robot/state (the subtask layer's ``up`` and the
    task layer's ``below_state``): the deployment's rules, made from the peers' resolved
    keys, let the two layers talk there, and a client still may not read it."""
    text = LAYERS.read_text().replace(
        "record = false", f'record = false\nzenoh = "secure"\ncredentials = "{credentials}"'
    )
    text = text.replace('config = { start = "Home", state_period_s = 0.2 }',
                        'config = { start = "Home", state_period_s = 0.2 }\nkeys = { up = "data/robot/state" }')
    text = text.replace('name = "task"\nkind = "task"\n', 'name = "task"\nkind = "task"\nkeys = { below_state = "data/robot/state" }\n')  # fmt: skip
    path = tmp_path / "remapped.toml"
    path.write_text(text)
    launch = Launch(load_deployment(path), robot="it-secure-remap", port=0, echo=None)
    try:
        launch.start()
        assert launch.acl, "a profile that denies by default gets the deployment's own rules"
        rules = json.loads(Path(launch.acl).read_text())["rules"]
        remapped = "opportune/it-secure-remap/data/robot/state"
        assert any(r["id"] == "subtask publishes" and remapped in r["key_exprs"] for r in rules)
        assert any(r["id"] == "task subscribes" and remapped in r["key_exprs"] for r in rules)
        assert not any(r["id"].startswith("client") and remapped in r["key_exprs"] for r in rules)
        with zenoh.open(_outsider(Secured(launch, credentials, Counter(), tmp_path), cert=credentials / "client")) as s:
            peeked = Counter()
            sub = s.declare_subscriber(remapped, peeked)
            with Client(launch.robot, [launch.endpoint], 15, profile="secure-client",
                        credentials=str(credentials)) as c:  # fmt: skip
                assert c.session is not None
                statuses = Counter()
                status_sub = c.session.declare_subscriber(c.keys.of(topics.STATUS), statuses)
                now = launch.clock.now_s() if launch.clock else 0
                reply = c.submit(msgspec.structs.replace(GOTO, earliest_start_s=now, latest_end_s=now + 9000))
                assert isinstance(reply, Accepted), reply
                # done: the task layer heard the robot's states on the remapped key
                while not any(decode(b, TaskStatus).state == "done" for b in statuses.items):
                    assert statuses.wait_more(1, timeout_s=60), f"not done: {statuses.items}"
                status_sub.undeclare()
            sub.undeclare()
        assert peeked.n == 0, "a client read the robot's state on its remapped key"
        task_log = "\n".join(next(p for p in launch.peers if p.name == "task").output)
        assert "robot it-secure-remap at Home" in task_log
    finally:
        close_and_show(launch)
