"""`opportune up demo` on a free port and a robot name of its own, stopped by SIGINT at a random
moment 4-9 s in, N times: each launch's exit code and how long its stop took; "BAD" and the
launcher's last output for one that did not stop (a peer killed, or the launcher hung for 40 s).

    python bench/results/stop-hang/launches.py 60      # with the project's venv active
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 60
    opportune = shutil.which("opportune") or str(Path(sys.executable).with_name("opportune"))
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    bad = 0
    with tempfile.TemporaryDirectory() as data:
        for i in range(n):
            with socket.socket() as s:
                s.bind(("127.0.0.1", 0))
                port = s.getsockname()[1]
            launcher = subprocess.Popen(
                [opportune, "up", "demo", "--port", str(port), "--robot", f"stophang{os.getpid()}-{i}",
                 "--data-dir", data, "-q"],
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
            )  # fmt: skip
            time.sleep(random.uniform(4, 9))
            t0 = time.monotonic()
            launcher.send_signal(signal.SIGINT)
            try:
                out, _ = launcher.communicate(timeout=40)
            except subprocess.TimeoutExpired:
                launcher.kill()
                out = launcher.communicate()[0] + "\n<<the launcher did not exit within 40 s>>"
            failed = "did not stop" in out or "within 40 s" in out
            bad += failed
            print(i, launcher.returncode, f"{time.monotonic() - t0:.2f}s", "BAD" if failed else "", flush=True)
            if failed:
                print(out[-3000:], flush=True)
    print("bad", bad, "of", n)


if __name__ == "__main__":
    main()
