"""A real run recorded in several files (the recorder's split by duration and size), read
back as one: each file by the official ``mcap`` reader (its summary, every message fitting its
schema), all of them together by ``read_recording`` from the first file or the folder, and by
``opportune inspect``, ``plot``, ``foxglove --check`` and ``replay --check`` as one recording."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import msgspec
import pytest
from mcap.reader import make_reader

from opportune.components.launcher.deployment import PeerSpec, load_deployment
from opportune.components.launcher.launch import Launch
from opportune.components.replay.reading import read_recording
from tests.integration.test_recording import FIXTURE, run_to_the_end, show

pytestmark = pytest.mark.slow  # it starts processes

OPPORTUNE = [sys.executable, "-m", "opportune.components.cli"]


def test_a_run_split_into_files_reads_back_as_one(tmp_path: Path) -> None:
    deployment = load_deployment(FIXTURE)
    folder = tmp_path / "rec"
    limits = {"max_file_minutes": 0.02, "max_file_mib": 0.03, "keep_days": 0, "min_free_mib": 0}  # 1.2 s, 30 KiB
    peers = [
        PeerSpec(name=p.name, kind=p.kind, config={**p.config, "folder": str(folder), "limits": limits})
        if p.kind == "recorder" else p
        for p in deployment.file.peers
    ]  # fmt: skip
    deployment = msgspec.structs.replace(deployment, file=msgspec.structs.replace(deployment.file, peers=peers))
    launch = Launch(deployment, robot="it-split", port=0, echo=None)
    try:
        launch.start()
        final = run_to_the_end(launch, tasks=2)
    finally:
        codes = launch.close()
        show(launch, codes)
    assert codes == dict.fromkeys(codes, 0), codes
    files = sorted(folder.glob("*.mcap"))
    assert len(files) >= 3, files
    first = min(files, key=lambda p: len(p.name))
    assert first.name.startswith("recording-it-split-")

    # each file on its own, with the official reader: complete, its metadata, its messages valid
    total = 0
    clocked = []
    for path in sorted(files, key=lambda p: (len(p.name), p.name)):
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            assert summary is not None, f"{path.name} was finished with its summary"
            meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            assert meta["opportune"]["robot"] == "it-split"
            assert "part" in meta
            clocked.append("clock" in meta)  # from the file open when the mission clock started on
            if "clock" in meta:
                assert float(meta["clock"]["speed"]) == 300
            n = 0
            for schema, channel, message in reader.iter_messages():
                assert schema is not None and schema.encoding == "jsonschema", channel.topic
                jsonschema.validate(json.loads(message.data), json.loads(schema.data))
                n += 1
            assert summary.statistics is not None
            assert n == summary.statistics.message_count
            total += n
    assert clocked[-1] and clocked == sorted(clocked), clocked
    last_meta = read_recording(max(files, key=lambda p: p.stat().st_mtime)).metadata
    assert last_meta["recording"]["files"] == str(len(files))
    assert int(last_meta["recording"]["written"]) == total
    assert last_meta["recording"]["dropped"] == "0"

    # together: the first file, or the folder, is the whole recording, in log-time order
    whole = read_recording(first)
    assert whole.files == sorted(files, key=lambda p: (len(p.name), p.name)) and whole.complete
    assert len(whole.messages) == total
    times = [m.log_time_ns for m in whole.messages]
    assert times == sorted(times)
    assert read_recording(folder).files == whole.files
    ended = {}
    for m in whole.messages:
        if "/data/status/" in m.topic:
            ended[m.json()["task_id"]] = m.json()["state"]
    assert ended == {t: s.state for t, s in final.items()} and len(ended) == 2  # as seen live (done, or cancelled on a slow machine)

    # the commands read it as one
    inspect = subprocess.run([*OPPORTUNE, "inspect", str(folder), "--json"], capture_output=True, text=True, timeout=60)
    assert inspect.returncode == 0, inspect.stderr
    head = json.loads(inspect.stdout.splitlines()[0])
    assert head["messages"] == total and head["files"] == len(files)
    tasks = [json.loads(line) for line in inspect.stdout.splitlines() if '"kind": "task"' in line]
    assert {t["task_id"]: t["state"] for t in tasks} == ended
    check = subprocess.run([*OPPORTUNE, "replay", str(first), "--check"], capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stdout + check.stderr
    fox = subprocess.run([*OPPORTUNE, "foxglove", "--check", str(first)], capture_output=True, text=True, timeout=60)
    ran = any(m.topic.endswith("/data/state") and m.json().get("running") for m in whole.messages)
    if ran:
        assert fox.returncode == 0, fox.stdout + fox.stderr
    else:  # a loaded machine started the task layer late and both tasks were cancelled, nothing ran
        # (seen once in CI): then the panels of the running subtask, and only those, find nothing
        missing = [line for line in fox.stderr.splitlines() if line.startswith("missing: ")]
        assert fox.returncode == 1 and missing, fox.stdout + fox.stderr
        assert all("data/state.running." in line for line in missing), missing
    png = tmp_path / "split.png"
    plot = subprocess.run([*OPPORTUNE, "plot", str(first), "-o", str(png)], capture_output=True, text=True, timeout=120)
    assert plot.returncode == 0 and png.stat().st_size > 0, plot.stderr
