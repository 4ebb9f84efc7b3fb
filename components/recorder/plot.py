"""``opportune plot``: the schedule of a recording as a Gantt chart (PNG).

One row per subtask, coloured by task, over mission time.  In each row the
upper bar is the plan -- every schedule that moved the subtask, drawn lightly
over each other, the last one outlined -- and the lower bar is what the robot
really did (hatched when it was interrupted or failed).  A dashed line marks
each reschedule, labelled with its cause where the recording shows one.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display: files only

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import FuncFormatter, MultipleLocator  # noqa: E402

from opportune.components.runtime.clock import format_mission  # noqa: E402

from .reading import Recording  # noqa: E402
from .timeline import Timeline, timeline  # noqa: E402


def plot_recording(recording: Recording, out: Path) -> Timeline:
    tl = timeline(recording)
    rows = list(tl.rows.values())
    tasks = tl.tasks()
    colours = {t: plt.get_cmap("tab10")(k % 10) for k, t in enumerate(tasks)}
    height = max(4.0, 0.42 * len(rows) + 0.14 * len(tl.reschedules) + 2.2)
    fig, ax = plt.subplots(figsize=(13, height), dpi=110)
    end = max(
        [tl.end_s] + [e for r in rows for _, e in r.plans] + [e for r in rows for _, e, _ in r.executed]
    )
    for y, row in enumerate(rows):
        c = colours[row.task_id]
        for k, (s, e) in enumerate(row.plans):
            last = k == len(row.plans) - 1
            ax.barh(y - 0.18, e - s, left=s, height=0.34, color=c, alpha=0.15)
            if last:  # the plan it ended with, outlined
                ax.barh(y - 0.18, e - s, left=s, height=0.34, fill=False, edgecolor=c, linewidth=1.3)
        for s, e, outcome in row.executed:
            ax.barh(y + 0.18, max(e - s, end / 400), left=s, height=0.34, color=c,
                    hatch="//" if outcome not in ("done", "running") else None,
                    edgecolor="black" if outcome != "done" else c, linewidth=0.6)  # fmt: skip
    # Reschedules come in bursts (three tasks in two minutes): number the lines
    # and list the causes beside the chart, where the labels cannot collide.
    notes = []
    for k, r in enumerate(tl.reschedules, 1):
        ax.axvline(r.t_s, color="0.35", linestyle="--", linewidth=0.8, zorder=0)
        ax.annotate(str(k), (r.t_s, 1.0), xycoords=("data", "axes fraction"), xytext=(0, 3 + 9 * (k % 2)),
                    textcoords="offset points", fontsize=7, color="0.25", ha="center", va="bottom")  # fmt: skip
        notes.append(f"{k:>2}  {format_mission(r.t_s):>6}  {r.cause or '(cause not recorded)'}")
    labels = [
        r.subtask_id + (f" ({tl.outcomes[r.task_id]})" if tl.outcomes.get(r.task_id) == "cancelled" else "")
        for r in rows
    ]
    ax.set_yticks(range(len(rows)), labels, fontsize=8)
    ax.set_ylim(len(rows) - 0.5, -0.5)  # the first planned on top
    ax.set_xlim(0, end * 1.02 if end else 60)
    step = _tick(end)
    ax.xaxis.set_major_locator(MultipleLocator(step))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: format_mission(x)))
    ax.set_xlabel("mission time (m:ss)")
    ax.grid(axis="x", color="0.9")
    ax.set_axisbelow(True)
    handles = [Patch(color=colours[t], label=t) for t in tasks]
    handles += [
        Patch(facecolor="0.8", edgecolor="0.3", label="plan (upper: every schedule, last outlined)"),
        Patch(facecolor="0.4", label="executed (lower)"),
        Patch(facecolor="white", edgecolor="black", hatch="//", label="interrupted / failed"),
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    if notes:
        ax.text(1.02, 0.0, "reschedules\n" + "\n".join(notes), transform=ax.transAxes, fontsize=7,
                family="monospace", va="bottom", ha="left")  # fmt: skip
    meta = recording.metadata.get("opportune", {})
    title = (
        f"{Path(meta.get('deployment', '') or recording.path.name).name}, robot {meta.get('robot', '?')}: "
    )
    title += f"{tl.schedules} schedules, {len(tl.reschedules)} reschedules (dashed)"
    ax.set_title(title, fontsize=10, pad=22, loc="left")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return tl


def _tick(end_s: float) -> float:
    for step in (60, 120, 300, 600, 900, 1800, 3600):
        if end_s / step <= 14:
            return step
    return 7200
