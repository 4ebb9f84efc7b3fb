"""``bench mornings``'s options: read by the command line and by ``python -m
...mornings_bench`` (run on older trees), so neither imports the other."""

from __future__ import annotations

import argparse
from pathlib import Path


def mornings_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--seeds", default="1-12", help="a range A-B or a comma list (default 1-12)")
    ap.add_argument("--repeat", type=int, default=2, help="runs of each morning (default 2)")
    ap.add_argument("--label", default="this tree", help="the table's title")
    ap.add_argument("--policy", default="slides", help="the repair policy the mornings are played under")
    ap.add_argument("--no-hindsight", action="store_true", help="skip each morning's hindsight bound")
    ap.add_argument("--out", type=Path, help="also write the rows as JSON here")
