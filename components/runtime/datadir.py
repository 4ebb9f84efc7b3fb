"""Where Opportune writes: the data folder, and the runtime folder of running deployments.

The data folder holds what runs leave behind: ``recordings/`` (MCAP, with
each run's peer logs beside it), ``journal/`` (the task layers' pools) and
``bench/results/``.  It is, in this order:

1. ``--data-dir`` (the command sets ``OPPORTUNE_DATA_DIR`` from it, so the
   peers and benchmarks it starts write there too);
2. ``$OPPORTUNE_DATA_DIR``;
3. the Opportune checkout the command runs in (the working folder or a
   parent holds Opportune's pyproject.toml): as before, ``recordings/`` and
   ``journal/`` of the checkout;
4. ``$XDG_DATA_HOME/opportune``, by default ``~/.local/share/opportune``.

The runtime folder holds one small state file per running deployment
(``opportune up`` writes it, :mod:`opportune.components.launcher.discovery`
reads it): ``$OPPORTUNE_RUNTIME_DIR``, else ``$XDG_RUNTIME_DIR/opportune``,
else ``<temp>/opportune-<uid>``.  Tests point it at a folder of their own.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

DATA_ENV = "OPPORTUNE_DATA_DIR"
RUNTIME_ENV = "OPPORTUNE_RUNTIME_DIR"
KEEP_OLD_JOURNALS = 5  # journals of earlier missions kept per journal (``*.old``)


def checkout_root(start: Path | None = None) -> Path | None:
    """The Opportune checkout that ``start`` (the working folder) is in, if any."""
    here = (start or Path.cwd()).resolve()
    for folder in (here, *here.parents):
        project = folder / "pyproject.toml"
        if project.is_file() and (folder / "components").is_dir():
            try:
                text = project.read_text(encoding="utf-8")
            except OSError:
                continue
            if 'name = "opportune"' in text:
                return folder
    return None


def data_dir() -> Path:
    """The data folder (see the module's docstring for the order)."""
    given = os.environ.get(DATA_ENV)
    if given:
        return Path(given).expanduser().resolve()
    root = checkout_root()
    if root is not None:
        return root
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "opportune"


def recordings_dir() -> Path:
    return data_dir() / "recordings"


def results_dir() -> Path:
    return data_dir() / "bench" / "results"


def runtime_dir() -> Path:
    """The folder of the running deployments' state files (created, private to the user)."""
    given = os.environ.get(RUNTIME_ENV)
    if given:
        folder = Path(given).expanduser()
    elif os.environ.get("XDG_RUNTIME_DIR"):
        folder = Path(os.environ["XDG_RUNTIME_DIR"]) / "opportune"
    else:
        folder = Path(tempfile.gettempdir()) / f"opportune-{os.getuid()}"
    folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    return folder


def prune_old_journals(folder: Path, keep: int = KEEP_OLD_JOURNALS) -> list[Path]:
    """Keep the newest ``keep`` journals of earlier missions per journal; the removed files.

    The task layer moves a journal of another mission aside as
    ``<name>.sqlite.<epoch>.old`` (with its ``-wal``/``-shm`` parts): kept for a
    look, but not for ever."""
    if not folder.is_dir():
        return []
    groups: dict[str, list[tuple[float, str]]] = {}
    for path in folder.glob("*.old"):
        name, _, rest = path.name.partition(".sqlite.")
        epoch = rest.removesuffix(".old")
        try:
            when = float(epoch)
        except ValueError:
            when = path.stat().st_mtime
        groups.setdefault(name, []).append((when, path.name))
    removed: list[Path] = []
    for entries in groups.values():
        for _, name in sorted(entries, reverse=True)[keep:]:
            for part in folder.glob(f"{name}*"):  # the .old file and its -wal, -shm
                part.unlink(missing_ok=True)
                removed.append(part)
    return removed
