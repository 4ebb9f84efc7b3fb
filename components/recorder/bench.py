"""``opportune bench recorder``: the recorder's sustained rate, and its losses.

Two phases in one run, each with a fresh publisher *process* (never a fork:
ZENOH.md) that sends ``count`` messages of ``size`` bytes as fast as it can:

1. a bare Zenoh subscriber whose callback only counts -- the ceiling;
2. the recorder's own path: the callback hands each sample to
   :class:`~.writer.ThreadedWriter`, whose thread writes the MCAP file
   (zstd chunks, flushed every half second), exactly as the peer does.

The publisher waits for the receiver's liveliness token (readiness, not a
sleep) and publishes with congestion control BLOCK, so a slow receiver slows
it instead of Zenoh dropping; the loss count is then what did not reach the
file (sent minus written).  The rate is messages over the time from the first
one received to the last one written.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from opportune.components.launcher.launch import free_port
from opportune.components.runtime.session import open_session, wait_alive

from .writer import RecordingFile, ThreadedWriter

KEY = "opportune/bench-recorder/data/load"


def _publish(connect: str, count: int, size: int, congestion: str) -> int:
    """The publisher process: wait for the receiver, send, say how many were sent."""
    payload = b'{"pad":"' + b"x" * max(0, size - 10) + b'"}'
    cc = zenoh.CongestionControl.BLOCK if congestion == "block" else zenoh.CongestionControl.DROP
    with open_session("peer", listen=["tcp/127.0.0.1:0"], connect=[connect]) as session:
        if not wait_alive(session, "opportune/bench-recorder/alive/receiver", 20.0):
            print("no receiver", file=sys.stderr)
            return 1
        pub = session.declare_publisher(KEY, encoding="application/json", congestion_control=cc)
        for _ in range(count):
            pub.put(payload)
        session.put(KEY + "/end", b"{}", congestion_control=zenoh.CongestionControl.BLOCK)
        print(f"sent {count}", flush=True)
    return 0


def _phase(name: str, count: int, size: int, congestion: str, out: Path | None) -> dict[str, Any]:
    port = free_port()
    got = {"n": 0, "first": 0.0, "last": 0.0}
    ended = threading.Event()
    writer: ThreadedWriter | None = None
    if name == "recorder":
        assert out is not None
        writer = ThreadedWriter(RecordingFile(out, {"bench": "recorder"}))

    def count_only(_sample: zenoh.Sample) -> None:
        if got["n"] == 0:
            got["first"] = time.perf_counter()
        got["n"] += 1
        got["last"] = time.perf_counter()

    def record(sample: zenoh.Sample) -> None:
        if got["n"] == 0:
            got["first"] = time.perf_counter()
        got["n"] += 1
        writer.on_sample(sample)  # type: ignore[union-attr]

    with open_session("peer", listen=[f"tcp/127.0.0.1:{port}"]) as session:
        sub = session.declare_subscriber(KEY, count_only if writer is None else record)
        end = session.declare_subscriber(KEY + "/end", lambda _s: ended.set())
        token = session.liveliness().declare_token("opportune/bench-recorder/alive/receiver")
        publisher = subprocess.Popen(
            [sys.executable, "-m", "opportune.components.recorder.bench", "--publish", f"tcp/127.0.0.1:{port}",
             str(count), str(size), congestion],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
        output, _ = publisher.communicate(timeout=300)
        ended.wait(timeout=30)
        sub.undeclare()
        end.undeclare()
        token.undeclare()
    written = got["n"]
    if writer is not None:
        while writer.written + writer.failed < got["n"] and writer.queue.qsize():
            time.sleep(0.001)  # the writer thread is still draining: its time counts
        deadline = time.monotonic() + 60
        while writer.written + writer.failed < got["n"] and time.monotonic() < deadline:
            time.sleep(0.001)
        got["last"] = time.perf_counter()
        written = writer.written
        writer.close()
    elapsed = max(1e-9, got["last"] - got["first"])
    sent = count if "sent" in output else 0
    return {
        "phase": name,
        "sent": sent,
        "received": got["n"],
        "written": written,
        "lost": sent - written,
        "seconds": elapsed,
        "rate": written / elapsed,
        "publisher": output.strip(),
    }


def run(count: int, size: int, congestion: str, keep: Path | None) -> int:
    print(
        f"opportune bench recorder: {count} messages of {size} bytes, publisher in another process, congestion {congestion}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        out = keep or Path(tmp) / "bench.mcap"
        results = [
            _phase("bare", count, size, congestion, None),
            _phase("recorder", count, size, congestion, out),
        ]
        size_mb = out.stat().st_size / 1e6
    for r in results:
        label = (
            "bare subscriber (counts only)" if r["phase"] == "bare" else "recorder (enqueue + MCAP writer)"
        )
        print(
            f"  {label:<34} {r['rate']:>10,.0f} msg/s  received {r['received']}/{r['sent']}, written {r['written']}, lost {r['lost']}  ({r['seconds']:.2f} s)"
        )
    print(f"  the recording: {size_mb:.1f} MB (zstd)")
    bad = [r for r in results if r["lost"] or not r["sent"]]
    for r in bad:
        print(f"  {r['phase']}: lost {r['lost']} ({r['publisher']})", file=sys.stderr)
    return 1 if bad else 0


def register_bench(which: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """``opportune bench recorder``, added to the bench command's subcommands."""
    r = which.add_parser(
        "recorder", help="the recorder's sustained rate with no loss, beside a bare subscriber"
    )
    r.add_argument("--count", type=int, default=200_000)
    r.add_argument("--size", type=int, default=200, help="payload bytes")
    r.add_argument("--congestion", choices=["block", "drop"], default="block")
    r.add_argument("--keep", type=Path, help="keep the recording at this path")
    r.set_defaults(run=lambda a: run(a.count, a.size, a.congestion, a.keep))


if __name__ == "__main__":
    if len(sys.argv) == 6 and sys.argv[1] == "--publish":
        sys.exit(_publish(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]))
    print("usage: opportune bench recorder", file=sys.stderr)
    sys.exit(2)
