"""The Gantt chart reads at 5 tasks and at 40: windows drawn, causes listed
below, no label over another, the title naming the scenario; and no layout
warning from matplotlib (each one fails the test)."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Literal

import msgspec
import pytest

from opportune.components.replay.plot import draw  # noqa: E402
from opportune.components.replay.reading import Recorded, Recording, read_recording  # noqa: E402
from opportune.components.replay.timeline import timeline  # noqa: E402
from opportune.schemas.pool import PooledTask, TaskPool  # noqa: E402
from opportune.schemas.schedule import Schedule, ScheduledSubtask  # noqa: E402
from opportune.schemas.state import FinishedSubtask, RobotState, RunningSubtask  # noqa: E402
from opportune.schemas.task import Subtask, Task, TaskRequest  # noqa: E402
from tests.conftest import ROOT  # noqa: E402

pytest.importorskip("matplotlib", reason="the plot extra: pip install 'opportune[plot]'")


DEMO = ROOT / "recordings" / "demo.mcap"


def _task(k: int, t_s: int) -> Task:
    tid = f"t{k}-DeliverDrink"
    request = TaskRequest(type="DeliverDrink", owner=f"Owner{k}", earliest_start_s=t_s, latest_end_s=t_s + 5400)
    subs = [
        Subtask(id=f"{tid}.{name}", task_id=tid, type=name, owner=f"Owner{k}", start_location="A", end_location="B",
                earliest_start_s=t_s, latest_end_s=t_s + 5400, priority=1 + k % 9, operation_s=60)
        for name in ("make", "deliver")
    ]  # fmt: skip
    return Task(id=tid, request=request, subtasks=subs, accepted_at_s=t_s)


def synthetic(n: int) -> Recording:
    """A morning of ``n`` tasks: half arrive in a burst at the start (reschedules a second
    apart), the rest one every few minutes; each new task reorders the chain; the robot
    runs the chain's head, one in seven subtasks interrupted, with long causes."""
    messages: list[Recorded] = []
    ns = lambda t: int(t * 1e9)  # noqa: E731
    put = lambda t, key, value: messages.append(Recorded(f"opportune/syn/data/{key}", None, ns(t), ns(t), msgspec.json.encode(value)))  # noqa: E731
    tasks: list[Task] = []
    done: list[str] = []
    arrivals = [k * 2 for k in range(n // 2)] + [n + 240 * k for k in range(n - n // 2)]
    t = 0.0
    for k, at in enumerate(arrivals, 1):
        t = float(at)
        tasks.append(_task(k, at))
        pending = [s for task in tasks for s in task.subtasks if s.id not in done]
        order = pending[k % 3 :] + pending[: k % 3]  # the new task moves the others
        entries, clock = [], int(t)
        for s in order:
            entries.append(ScheduledSubtask(subtask_id=s.id, task_id=s.task_id, start_s=clock, end_s=clock + 90,
                                            start_location="A", end_location="B", priority=s.priority))  # fmt: skip
            clock += 90
        put(t, "pool", TaskPool(robot="syn", t_s=int(t), tasks=[PooledTask(task=x, state="scheduled") for x in tasks]))
        put(t + 0.1, "schedule", Schedule(robot="syn", computed_at_s=int(t), entries=entries))
        if k % 5 == 0:  # a long cause, to be cut at its column
            put(t + 0.05, "decisions", {"t_s": int(t), "action": "reschedule", "reason": "a blocked path between Corridor1 and Corridor2 makes every task on floor 2 late " * 3})  # fmt: skip
        if at >= n and entries:  # the robot works through the head of the chain
            head = entries[0]
            put(t + 1, "state", RobotState(robot="syn", t_s=int(t) + 1, location="A",
                                           running=RunningSubtask(subtask_id=head.subtask_id, started_at_s=int(t) + 1, expected_end_s=int(t) + 90, end_location="B")))  # fmt: skip
            outcome: Literal["interrupted", "done"] = "interrupted" if k % 7 == 0 else "done"
            put(t + 90, "state", RobotState(robot="syn", t_s=int(t) + 90, location="B",
                                            finished=FinishedSubtask(subtask_id=head.subtask_id, outcome=outcome, t_s=int(t) + 90)))  # fmt: skip
            if outcome == "done":
                done.append(head.subtask_id)
    return Recording(
        path=Path("synthetic.mcap"),
        messages=messages,
        metadata={"opportune": {"robot": "syn", "deployment": "deploy/demo.toml"}, "clock": {"epoch": "0", "speed": "1"}},
        schemas={},
        channels={},
    )


def _texts_overlap(fig) -> list[tuple[str, str]]:  # noqa: ANN001
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    from matplotlib.text import Text

    found = fig.findobj(Text)
    texts = list({id(t): t for t in found if t.get_visible() and t.get_text().strip()}.values())
    boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in texts]
    clashes = []
    for i, (a, box_a) in enumerate(boxes):
        for b, box_b in boxes[i + 1 :]:
            if box_a.overlaps(box_b) and box_a.intersection(box_a, box_b).width > 0.5 and box_a.intersection(box_a, box_b).height > 0.5:  # fmt: skip
                clashes.append((a[:40], b[:40]))
    return clashes


def _fig_bounds_ok(fig) -> bool:  # noqa: ANN001
    """Every text inside the picture: nothing cut at an edge."""
    renderer = fig.canvas.get_renderer()
    w, h = fig.canvas.get_width_height()
    from matplotlib.text import Text

    for t in fig.findobj(Text):
        if t.get_visible() and t.get_text().strip():
            box = t.get_window_extent(renderer)
            if box.x0 < -1 or box.y0 < -1 or box.x1 > w + 1 or box.y1 > h + 1:
                return False
    return True


@pytest.mark.parametrize("n", [5, pytest.param(40, marks=pytest.mark.slow)])
def test_the_gantt_reads_at_5_and_40_tasks(n, tmp_path):
    recording = synthetic(n)
    tl = timeline(recording)
    assert len(tl.tasks()) == n and len(tl.reschedules) >= n // 2
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a layout warning of matplotlib fails the test
        fig = draw(tl, recording, title="scenario burst")
        fig.savefig(tmp_path / f"gantt-{n}.png")
    assert _texts_overlap(fig) == []
    assert _fig_bounds_ok(fig)
    texts = [t.get_text() for t in fig.texts]
    assert any(t.startswith("scenario burst, robot syn") for t in texts)  # the title names the scenario
    causes = "\n".join(t for t in texts if "added" in t)
    assert all(f"t{k}-DeliverDrink added" in causes or "..." in causes for k in (1, n))
    ax = fig.axes[0]
    windows = [p for p in ax.patches if p.get_facecolor()[:3] == pytest.approx((0xE6 / 255, 0xEA / 255, 0xEF / 255), abs=0.01)]
    assert len(windows) == n  # one window a task
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_the_demo_chart_names_its_scenario_and_draws_windows():
    recording = read_recording(DEMO)
    tl = timeline(recording)
    assert tl.windows and all(hi > lo for lo, hi in tl.windows.values())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = draw(tl, recording, title="scenario demo")
    assert _texts_overlap(fig) == [] and _fig_bounds_ok(fig)
    assert any(t.get_text().startswith("scenario demo, robot demo") for t in fig.texts)
    import matplotlib.pyplot as plt

    plt.close(fig)
