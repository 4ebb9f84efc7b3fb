"""A soak's figures: per process, memory, open files and threads from the end of the first
morning on (the level people compare with: start-up and the first solves are behind it); the
recordings' and journals' sizes; what was lost, held twice, contradicted.  As JSON, markdown
and a PNG (matplotlib, as ``opportune plot``)."""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any

from .plan import DAY_S
from .run import SoakResult

# The level is taken once the first day is behind (a soak of one day: once its morning's requests
# have come, 08:00 + 4 h): start-up and the first solves, which take wall seconds, are behind it.
LEVEL_AT_S = 4 * 3600


# The level is the median of what the first two mission hours from there say, each column on its own:
# one sample alone may fall in a restart (a peer killed at that moment: a few MiB, one thread), and
# the seven-day soak's r2/scheduler then read +650 %.
LEVEL_FOR_S = 2 * 3600


def level_at(result: SoakResult) -> int:
    return DAY_S if result.plan.days >= 2 else LEVEL_AT_S


FLAT = 0.10  # within 10 % of that level: flat


def _level(after: list[tuple[float, int, int, int]], since: int) -> tuple[float, int, int, int]:
    """(mission s, RSS, open files, threads): each the median over the level's hours."""
    window = [x for x in after if x[0] < since + LEVEL_FOR_S] or after[:1]
    rss, files, threads = (int(statistics.median(x[k] for x in window)) for k in (1, 2, 3))
    return window[0][0], rss, files, threads


def peer_figures(result: SoakResult) -> dict[str, dict[str, Any]]:
    """Per process label: RSS (MiB) at the level, the highest after it, the last; the growth; files, threads."""
    out: dict[str, dict[str, Any]] = {}
    labels = sorted({label for s in result.samples for label in s.peers})
    for label in labels:
        series = [(s.mission_s, *s.peers[label]) for s in result.samples if label in s.peers]
        after = [x for x in series if x[0] >= level_at(result)] or series[-1:]
        level = _level(after, level_at(result))
        rss_max = max(x[1] for x in after)
        files_max = max(x[2] for x in after)
        threads_max = max(x[3] for x in after)
        out[label] = {
            "rss_mib_level": round(level[1] / 1024, 1),
            "rss_mib_max_after": round(rss_max / 1024, 1),
            "rss_mib_last": round(series[-1][1] / 1024, 1),
            "rss_growth": round(rss_max / level[1] - 1, 3) if level[1] else None,
            "open_files_level": level[2],
            "open_files_max_after": files_max,
            "threads_level": level[3],
            "threads_max_after": threads_max,
            "threads_last": series[-1][3],
            "samples": len(series),
        }
    return out


def to_json(result: SoakResult) -> dict[str, Any]:
    last = result.samples[-1] if result.samples else None
    return {
        "days": result.plan.days, "robots": result.robots, "speed": result.speed, "seed": result.plan.seed,
        "requests": result.plan.scenario.requests, "ended": result.ended, "failure": result.failure,
        "wall_s": round(result.wall_s, 1), "mission_s": round(result.mission_s), "data_on": result.data_on,
        "asked": result.asked, "replies": result.replies, "refusals": result.refusals,
        "accepted": result.accepted, "outcomes": result.outcomes,
        "tasks_lost": len(result.lost), "lost": result.lost,
        "tasks_held_twice": len(result.held_twice), "held_twice": result.held_twice,
        "two_subtasks_at_once": result.two_at_once,
        "robot_tasks_lost": result.robot_lost, "robot_replies_contradicted": result.robot_contradicted,
        "replies_contradicted": len(result.contradicted), "contradicted": result.contradicted,
        "not_ended": result.not_ended, "refused_storage_unavailable": result.refused_storage,
        "kills": [{k: v for k, v in kill.items() if k != "wall"} for kill in result.kills],
        "full_disk": result.disk, "recorder_said": result.recorder_said,
        "recordings_bytes_max": max((s.recordings for s in result.samples), default=0),
        "recordings_bytes_last": last.recordings if last else 0,
        "recording_files_max": max((s.recording_files for s in result.samples), default=0),
        "journal_bytes_max": max((s.journal for s in result.samples), default=0),
        "journal_bytes_last": last.journal if last else 0,
        "peers": peer_figures(result),
        "series": [{"wall_s": s.wall_s, "mission_s": s.mission_s, "recordings": s.recordings,
                    "recording_files": s.recording_files, "journal": s.journal, "free": s.free,
                    "peers": s.peers} for s in result.samples],
    }  # fmt: skip


def markdown(result: SoakResult, command: str, load: str, png: str) -> str:
    d = to_json(result)
    peers = d["peers"]
    grown = [label for label, f in peers.items() if f["rss_growth"] is not None and f["rss_growth"] > FLAT]
    lines = [
        "# opportune bench soak", "",
        f"`{command}`; {load}.", "",
        f"{result.plan.days} simulated days of random mornings (seed {result.plan.seed}, {d['requests']} requests), "
        f"a fleet of {result.robots} robots at x{result.speed:g}, the data folder on {result.data_on}: "
        f"{d['wall_s']} s of wall time, {d['mission_s'] / 3600:.1f} h of mission; ended {d['ended'] or 'early'}"
        + (f", **failed**: {d['failure']}" if d["failure"] else "") + ".", "",
        f"- requests asked {d['asked']}, told: " + ", ".join(f"{n} {k}" for k, n in sorted(d["replies"].items())),
        f"- tasks accepted {d['accepted']}, how they ended: "
        + ", ".join(f"{n} {s}" for s, n in sorted(d["outcomes"].items())),
        f"- **tasks lost {d['tasks_lost']}**"
        + (f" ({sum('after it had ended' in x for x in d['lost'])} after they had ended, "
           f"{sum('while under way' in x for x in d['lost'])} while under way)" if d["lost"] else "")
        + f", **held twice {d['tasks_held_twice']}**, "
        f"**replies contradicted {d['replies_contradicted']}**; not ended with a reason {len(d['not_ended'])}; "
        f"two subtasks at once on a robot {len(d['two_subtasks_at_once'])}; on the robots' own layers: tasks lost "
        f"{len(d['robot_tasks_lost'])}, replies contradicted {len(d['robot_replies_contradicted'])}",
        f"- peers killed: {len([k for k in d['kills'] if 'skipped' not in k])} "
        f"({', '.join(k['peer'] for k in d['kills'] if 'skipped' not in k) or 'none'})",
        f"- the full disk: {d['full_disk'] or 'not on this run'}; requests refused with storage_unavailable "
        f"{d['refused_storage_unavailable']}; the recorder said: {'; '.join(d['recorder_said']) or 'nothing'}",
        f"- recordings at most {d['recordings_bytes_max'] / 2**20:.1f} MiB in at most {d['recording_files_max']} files "
        f"(last {d['recordings_bytes_last'] / 2**20:.1f} MiB); journals at most {d['journal_bytes_max'] / 2**10:.0f} KiB "
        f"(last {d['journal_bytes_last'] / 2**10:.0f} KiB)", "",
        f"Per process, from mission {level_at(result) // 3600} h on (the level: the median of its first "
        f"{LEVEL_FOR_S // 3600} h; then the highest; "
        f"flat: within {FLAT:.0%}){': grew more: ' + ', '.join(grown) if grown else ': all flat'}.", "",
        "| process | RSS level | RSS max after | RSS last | growth | open files level / max | threads level / max / last |",
        "|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for label, f in peers.items():
        growth = f"{100 * f['rss_growth']:+.1f} %" if f["rss_growth"] is not None else "?"
        lines.append(f"| {label} | {f['rss_mib_level']} MiB | {f['rss_mib_max_after']} MiB | {f['rss_mib_last']} MiB | "
                     f"{growth} | {f['open_files_level']} / {f['open_files_max_after']} | "
                     f"{f['threads_level']} / {f['threads_max_after']} / {f['threads_last']} |")  # fmt: skip
    lines += ["", f"![RSS, open files, threads per process; recordings and journals]({png})", ""]
    for what in ("refusals", "lost", "held_twice", "contradicted", "not_ended", "two_subtasks_at_once", "robot_tasks_lost",
                 "robot_replies_contradicted"):
        for text in d[what][:20]:
            lines.append(f"- {what}: {text}")
    return "\n".join(lines) + "\n"


def plot(result: SoakResult, out: Path) -> bool:
    """The PNG: per process RSS, open files and threads over mission days; the sizes on disk."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, axes = plt.subplots(4, 1, figsize=(12, 13), sharex=True)
    labels = sorted({label for s in result.samples for label in s.peers})
    for label in labels:
        xs = [s.mission_s / DAY_S for s in result.samples if label in s.peers]
        for k, ax in enumerate(axes[:3]):
            ys = [s.peers[label][k] / (1024 if k == 0 else 1) for s in result.samples if label in s.peers]
            ax.plot(xs, ys, label=label, linewidth=1)
    days = [s.mission_s / DAY_S for s in result.samples]
    axes[3].plot(days, [s.recordings / 2**10 for s in result.samples], label="recordings (KiB)")
    axes[3].plot(days, [s.journal / 2**10 for s in result.samples], label="journals (KiB)")
    free = axes[3].twinx()
    free.plot(days, [s.free / 2**20 for s in result.samples], color="green", linestyle=":", label="free (MiB)")
    free.set_ylabel("free on the data disk (MiB, dotted)")
    for ax, title in zip(axes, ("RSS (MiB)", "open files", "threads", "recordings, journals (KiB)"), strict=True):
        ax.set_ylabel(title)
        ax.grid(alpha=0.3)
    if result.disk:
        for d in result.disk:
            at = d.get("filled_at_s", d.get("emptied_at_s", 0)) / DAY_S
            for ax in axes:
                ax.axvline(at, color="red", linestyle="--", linewidth=0.8)
    for kill in result.kills:
        for ax in axes[:1]:
            ax.axvline(kill["at_s"] / DAY_S, color="grey", linestyle=":", linewidth=0.8)
    axes[0].legend(fontsize=6, ncol=4, loc="upper left")
    axes[3].legend(fontsize=7, loc="upper left")
    axes[3].set_xlabel("mission days (grey: a peer killed; red: the disk filled, emptied)")
    fig.suptitle(f"opportune bench soak: {result.plan.days} days, {result.robots} robots, x{result.speed:g}")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return True


def write(result: SoakResult, folder: Path, command: str, load: str) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"soak-{result.plan.days}d-{result.robots}r"
    js, md, png = folder / f"{stem}.json", folder / f"{stem}.md", folder / f"{stem}.png"
    js.write_text(json.dumps(to_json(result), indent=1) + "\n", encoding="utf-8")
    drawn = plot(result, png)
    md.write_text(markdown(result, command, load, png.name if drawn else "(no PNG: matplotlib missing)"),
                  encoding="utf-8")  # fmt: skip
    return [js, md, *([png] if drawn else [])]


def median_rss(result: SoakResult, label: str) -> float:
    xs = [s.peers[label][0] for s in result.samples if label in s.peers]
    return statistics.median(xs) / 1024 if xs else 0.0
