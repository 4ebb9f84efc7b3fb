"""Why a signal handler must not call Event.set: children that wait on an event in slices of no
time, each sent SIGTERM at a random moment, with the handler calling set() (the old stop flag).

    python bench/results/stop-hang/event_in_handler.py 200      # prints "hangs H of N"
"""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time

CHILD = """
import signal, threading
stop = threading.Event()
signal.signal(signal.SIGTERM, lambda *a: stop.set())
print("go", flush=True)
while not stop.is_set():
    stop.wait(0.0)
"""


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    hangs = 0
    for _ in range(n):
        child = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE)
        assert child.stdout is not None
        child.stdout.readline()
        time.sleep(random.uniform(0.0, 0.02))
        child.send_signal(signal.SIGTERM)
        try:
            child.wait(timeout=2)
        except subprocess.TimeoutExpired:
            hangs += 1
            child.kill()
            child.wait()
    print("hangs", hangs, "of", n)


if __name__ == "__main__":
    main()
