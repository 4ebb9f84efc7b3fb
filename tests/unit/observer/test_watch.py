"""The observer's screen (components/observer/watch.py): a terminal frame cut to the width and coloured."""

from __future__ import annotations


def test_a_terminal_frame_is_cut_to_the_width_and_coloured():
    import io

    from rich.console import Console
    from rich.text import Text

    from opportune.components.observer.watch import styled

    lines = ["pool: 1 task, 0 subtasks executed", "  t1-GoTo  cancelled GoTo for Ann " + "x" * 200]
    out = io.StringIO()
    console = Console(file=out, width=60, force_terminal=True, color_system="standard")
    console.print(styled(lines))
    shown = out.getvalue()
    plain = Text.from_ansi(shown).plain.splitlines()
    assert len(shown.splitlines()) == 2, "one screen line per frame line: cut, never wrapped"
    assert "\x1b[31m" in shown and "cancelled" in shown  # red for cancelled
    assert all(len(line) <= 60 for line in plain)
