"""``opportune list ...`` and ``opportune completion SHELL``: what there is, by name.

Built-in names resolve wherever Opportune is installed (``opportune up
office``, ``solve coffee``, ``demo --scenario coffee_redo``): these commands
list them, with what each is, and the deployments running on this machine.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from opportune.components.exits import EXIT_OK

KINDS = ("deployments", "scenarios", "pools", "types", "maps", "recordings")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    ls = sub.add_parser(
        "list",
        help="list the built-in deployments, scenarios, pools, task types or maps, or the recordings",
        epilog="examples:\n  opportune list deployments   # and which of them run here\n"
        "  opportune list types         # every task type with its parameters\n"
        "  opportune list scenarios --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ls.add_argument("kind", metavar="KIND", choices=KINDS, help="what to list: " + ", ".join(KINDS))
    ls.add_argument("--json", action="store_true", help="one JSON object per line")
    ls.set_defaults(run=_list)

    c = sub.add_parser(
        "completion",
        help="print the shell completion script for opportune (bash, zsh, fish)",
        epilog='examples:\n  eval "$(opportune completion bash)"        # in ~/.bashrc\n'
        "  opportune completion fish > ~/.config/fish/completions/opportune.fish",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    c.add_argument("shell", choices=["bash", "zsh", "fish"], help="your shell")
    c.set_defaults(run=_completion)


def pool_path(reference: str) -> Path:
    """A pool file, or a built-in pool's name (``coffee``)."""
    from opportune.components.domain.files import builtin_named

    if reference.endswith(".toml") or "/" in reference:
        return Path(reference)
    return builtin_named("pools", reference)


def rows(kind: str) -> list[dict[str, str]]:
    """What ``opportune list KIND`` shows, as records."""
    from opportune.components.domain.files import builtin_named, builtin_names, read_toml

    if kind == "types":
        from opportune.components.domain.catalog import find_catalog

        out = []
        for name, t in sorted(find_catalog().types.items()):
            params = ", ".join(
                f"{p} ({k}{', default ' + t.defaults[p] if p in t.defaults else ''})"
                for p, k in t.params.items()
            )
            out.append(
                {
                    "name": name,
                    "description": t.description,
                    "priority": str(t.priority),
                    "params": params or "none",
                }
            )
        return out
    if kind == "recordings":  # the data folder's, not built-in
        from opportune.components.replay.commands import recordings

        return recordings()
    folder = {"deployments": "", "scenarios": "scenarios", "pools": "pools", "maps": "maps"}[kind]
    out = []
    running = _running() if kind == "deployments" else {}
    for name in builtin_names(folder):
        try:
            data = read_toml(builtin_named(folder, name))
        except Exception:  # a broken built-in still lists, saying so
            data = {"description": "(unreadable)"}
        text = " ".join(str(data.get("description", "")).split())
        if kind == "maps" and not text:  # a map has no description field (it is a wire type): say its size
            locations, edges = data.get("locations", []), data.get("edges", [])
            text = f"{len(locations)} locations, {len(edges)} edges, {len(data.get('people', {}))} people"
        row = {"name": name, "description": text}
        if name in running:
            row["running"] = running[name]
        out.append(row)
    return out


def _running() -> dict[str, str]:
    from opportune.components.launcher.discovery import running

    found: dict[str, list[str]] = {}
    for r in running():
        found.setdefault(r.deployment, []).append(f"robot {r.robot} at {r.endpoint} (pid {r.pid})")
    return {name: "; ".join(where) for name, where in found.items()}


def _list(args: argparse.Namespace) -> int:
    records = rows(args.kind)
    if args.json:
        for r in records:
            print(json.dumps(r))
        return EXIT_OK
    width = max((len(r["name"]) for r in records), default=4)
    for r in records:
        if args.kind == "types":
            print(f"{r['name']:<{width}}  {r['description']} (priority {r['priority']})")
            print(f"{'':<{width}}  params: {r['params']}")
            continue
        line = f"{r['name']:<{width}}  {r['description']}"
        if "running" in r:
            line += f"  [running: {r['running']}]"
        print(line)
    return EXIT_OK


def _completion(args: argparse.Namespace) -> int:
    import argcomplete

    print(argcomplete.shellcode(["opportune"], shell=args.shell))
    return EXIT_OK
