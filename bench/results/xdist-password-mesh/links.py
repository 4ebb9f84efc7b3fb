"""How often a start of the test's deployment leaves two peers without a link (how the rates in
README.md were measured).

    nice -n 10 .venv/bin/python bench/results/xdist-password-mesh/links.py password 20

starts ``tests/fixtures/layers.toml`` plus a recorder under the profile (``password``, ``secure``,
``peer`` or a .json5 path) ``runs`` times, and reports per start the peers that, 10 s after their
session opened, were linked to fewer than all the others and the launcher
(``session.info.peers_zid()``), whether the task layer logged "scheduler is alive", and how many
gossip connects Zenoh gave up on.  Every peer gets Zenoh's log at ``RUST_LOG`` (by default the
orchestrator's trace, which names the links it opens and why they fail) through a
``sitecustomize`` in a temporary folder on PYTHONPATH; a start with a peer short of links keeps
the peers' output in the temporary folder it prints.
"""

from __future__ import annotations

import os
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT))

from opportune.components.launcher.deployment import load_deployment  # noqa: E402
from opportune.components.launcher.launch import Launch  # noqa: E402
from opportune.components.security.certs import make_credentials  # noqa: E402

SITE = """\
import os, sys, threading, time
import zenoh
zenoh.init_log_from_env_or("warn")
_open = zenoh.open
def _watched(conf):
    session = _open(conf)
    def count():
        time.sleep(float(os.environ["MESH_LINKS_AFTER_S"]))
        print(f"MESH-LINKS {len(list(session.info.peers_zid()))}", file=sys.stderr, flush=True)
    threading.Thread(target=count, daemon=True).start()
    return session
zenoh.open = _watched
"""


def main(profile: str, runs: int, after_s: float = 10.0) -> None:
    tmp = Path(tempfile.mkdtemp(prefix="mesh-links-"))
    (tmp / "site").mkdir()
    (tmp / "site" / "sitecustomize.py").write_text(SITE)
    os.environ["PYTHONPATH"] = str(tmp / "site")
    os.environ["MESH_LINKS_AFTER_S"] = str(after_s)
    os.environ.setdefault("RUST_LOG", "warn,zenoh::net::runtime::orchestrator=trace")
    credentials = tmp / "credentials"
    credentials.mkdir()
    make_credentials(credentials)
    text = (ROOT / "tests/fixtures/layers.toml").read_text().replace(
        "record = false", f'record = false\nzenoh = "{profile}"\ncredentials = "{credentials}"'
    )
    text += textwrap.dedent(f"""
        [[peers]]
        name = "recorder"
        kind = "recorder"
        config = {{ file = "{tmp / "run.mcap"}", flush_s = 0.2 }}
    """)
    path = tmp / "deployment.toml"
    path.write_text(text)
    short_runs = unheard = 0
    for i in range(runs):
        launch = Launch(load_deployment(path), robot=f"mesh{i}", port=0, echo=None)
        try:
            launch.start()
            deadline = time.monotonic() + after_s + 10
            while time.monotonic() < deadline:
                if all(any(line.startswith("MESH-LINKS") for line in p.output) for p in launch.peers):
                    break
                time.sleep(0.05)
        finally:
            launch.close()
        expected = str(len(launch.peers))  # the other peers and the launcher
        links = {p.name: next((x.split()[1] for x in p.output if x.startswith("MESH-LINKS")), "?") for p in launch.peers}
        short = {name: n for name, n in links.items() if n != expected}
        task = next(p for p in launch.peers if p.name == "task")
        heard = any("scheduler is alive" in line for line in task.output)
        gave_up = sum("Unable to connect to any locator" in x for p in launch.peers for x in p.output)
        short_runs += bool(short)
        unheard += not heard
        print(f"start {i}: short of links {short or 'none'}; task heard the scheduler: {heard}; "
              f"gossip connects given up: {gave_up}", flush=True)  # fmt: skip
        if short:
            kept = tmp / f"start{i}"
            kept.mkdir()
            for p in launch.peers:
                (kept / f"{p.name}.log").write_text("\n".join(p.output))
            print(f"  the peers' output: {kept}", flush=True)
    print(f"{profile}: {short_runs}/{runs} starts left a pair of peers unlinked; "
          f"in {unheard} the task layer never heard the scheduler")  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "password", int(sys.argv[2]) if len(sys.argv) > 2 else 10)
