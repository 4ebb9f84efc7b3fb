"""Pool files (components/domain/pool.py): every shipped pool loads; each bad one gets a clear error naming the
place, and nothing else happens; soft windows carried."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import pytest

from opportune.components.domain.pool import load_pool
from opportune.components.errors import PoolError
from tests.conftest import POOLS, ROOT

HEADER = """
map = "office"
now_s = 0
[robot]
location = "Home"
"""


TASK = """
[[tasks]]
id = "{id}"
type = "{type}"
owner = "Alice"
earliest_start_s = {w0}
latest_end_s = {w1}
params = {params}
"""


SUB = """
[[subtasks]]
id = "{id}"
task_id = "x"
type = "Visit"
owner = "Alice"
start_location = "{at}"
end_location = "{at}"
earliest_start_s = 0
latest_end_s = 3600
priority = 1
operation_s = 60
{extra}
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "pool.toml"
    path.write_text(text, encoding="utf-8")
    return path


def task(id="t", type="GoTo", w0=0, w1=1800, params='{ room = "Lab" }') -> str:  # noqa: A002
    return TASK.format(id=id, type=type, w0=w0, w1=w1, params=params)


def sub(id, at="Lab", extra="") -> str:  # noqa: A002
    return SUB.format(id=id, at=at, extra=extra)


def errors_of(path: Path) -> list[tuple[str, str]]:
    with pytest.raises(PoolError) as info:
        load_pool(path)
    return [(e.code, e.where) for e in info.value.errors]


def test_every_shipped_pool_loads():
    pools = sorted(POOLS.glob("*.toml"))
    assert len(pools) >= 5
    for path in pools:
        assert load_pool(path).subtasks


def test_the_all_fields_example_of_the_docs_loads(tmp_path):
    """docs/pool-format.md's example, every field given: its subtask depended on ``survey.x``, a subtask
    the example does not have, so the very file the docs show was refused (``unknown_dependency``)."""
    [example] = re.findall(r"```toml\n(.*?)```", (ROOT / "docs" / "pool-format.md").read_text(), re.S)
    pool = load_pool(write(tmp_path, example))  # no PoolError: every field, every reference, checks
    by_id = {s.id: s for s in pool.subtasks}
    assert {"survey.mail", "survey.lab"} <= set(by_id) and by_id["survey.lab"].depends_on in by_id


def test_the_all_fields_example_of_the_docs_has_a_schedule(tmp_path):
    """Copied as shown it is solved: its lab visit's cool-down of 600 s was shorter than the way
    from the mail room by the stairs (the example closes the lift) and the visit, and its service
    start by 20:00 left no order that reaches the lab in time."""
    from opportune.components.scheduler import plan
    from opportune.components.verify.validator import validate
    from opportune.schemas.solve import Optimal, entries_of

    [example] = re.findall(r"```toml\n(.*?)```", (ROOT / "docs" / "pool-format.md").read_text(), re.S)
    pool = load_pool(write(tmp_path, example))
    reply = plan(pool.subtasks, pool.map, pool.state, pool.now_s, pool.options)
    assert isinstance(reply, Optimal), reply
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries_of(reply)) == []


def test_malformed_toml(tmp_path):
    path = write(tmp_path, HEADER + "[[tasks]\n")
    [(code, where)] = errors_of(path)
    assert code == "malformed_toml" and where == f"{path}, line 6, column 8"  # the place, as tomllib found it


def test_missing_file(tmp_path):
    [(code, _)] = errors_of(tmp_path / "nope.toml")
    assert code == "file_not_found"


def test_wrong_type_names_the_field(tmp_path):
    path = write(tmp_path, HEADER + task().replace("latest_end_s = 1800", 'latest_end_s = "soon"'))
    [(code, where)] = errors_of(path)
    assert code == "invalid_field" and where.endswith("tasks[0].latest_end_s")


def test_negative_time(tmp_path):
    path = write(tmp_path, HEADER + task(w0=-5))
    [(code, where)] = errors_of(path)
    assert code == "invalid_field" and where.endswith("tasks[0].earliest_start_s")


def test_unknown_top_level_field(tmp_path):
    [(code, _)] = errors_of(write(tmp_path, "colour = 'red'\n" + HEADER + task()))
    assert code == "invalid_field"


def test_unknown_task_type(tmp_path):
    [(code, where)] = errors_of(write(tmp_path, HEADER + task(type="FlyToTheMoon")))
    assert code == "unknown_task_type" and where.endswith("tasks[0].type")


def test_unknown_location_in_params(tmp_path):
    [(code, where)] = errors_of(write(tmp_path, HEADER + task(params='{ room = "Atlantis" }')))
    assert code == "unknown_location" and where.endswith("tasks[0].params.room")


def test_missing_and_unknown_params(tmp_path):
    errs = errors_of(
        write(tmp_path, HEADER + task(type="Escort", params='{ person = "Bob", colour = "red" }'))
    )
    assert ("unknown_parameter", f"{tmp_path / 'pool.toml'}, tasks[0].params.colour") in errs
    assert any(code == "missing_parameter" for code, _ in errs)


def test_unknown_robot_location(tmp_path):
    [(code, where)] = errors_of(write(tmp_path, HEADER.replace('"Home"', '"Mars"') + task()))
    assert code == "unknown_location" and where.endswith("robot.location")


def test_unknown_map(tmp_path):
    [(code, _)] = errors_of(write(tmp_path, HEADER.replace('"office"', '"castle"') + task()))
    assert code == "unknown_builtin"  # and the error lists the built-in maps (test_cli_discovery.py)


def test_reversed_window(tmp_path):
    [(code, where)] = errors_of(write(tmp_path, HEADER + task(w0=1800, w1=600)))
    assert code == "reversed_window" and where.endswith("tasks[0].latest_end_s")


def test_unknown_subtask_location(tmp_path):
    errs = errors_of(write(tmp_path, HEADER + sub("a", at="Atlantis")))
    assert [code for code, _ in errs] == ["unknown_location", "unknown_location"]
    assert errs[0][1].endswith("subtasks[0] (a).start_location")
    assert errs[1][1].endswith("subtasks[0] (a).end_location")


def test_unknown_subtask_field(tmp_path):
    [(code, where)] = errors_of(write(tmp_path, HEADER + sub("a", extra="colour = 'red'")))
    assert code == "unknown_field" and where.endswith("subtasks[0]")


def test_dependency_on_a_missing_subtask(tmp_path):
    [(code, where)] = errors_of(write(tmp_path, HEADER + sub("a", extra='depends_on = "ghost"')))
    assert code == "unknown_dependency" and "(a).depends_on" in where


def test_dependency_cycle(tmp_path):
    text = (
        HEADER
        + sub("a", extra='depends_on = "b"')
        + sub("b", extra='depends_on = "c"')
        + sub("c", extra='depends_on = "a"')
    )
    errs = errors_of(write(tmp_path, text))
    assert [code for code, _ in errs] == ["dependency_cycle"]


def test_self_dependency(tmp_path):
    errs = errors_of(write(tmp_path, HEADER + sub("a", extra='depends_on = "a"')))
    assert [code for code, _ in errs] == ["dependency_cycle"]


def test_duplicate_ids(tmp_path):
    errs = errors_of(write(tmp_path, HEADER + sub("a") + sub("a")))
    assert [code for code, _ in errs] == ["duplicate_subtask"]
    errs = errors_of(write(tmp_path, HEADER + task(id="t") + task(id="t")))
    assert [code for code, _ in errs] == ["duplicate_task"]


def test_cooldown_without_dependency(tmp_path):
    [(code, _)] = errors_of(write(tmp_path, HEADER + sub("a", extra="cooldown_s = 300")))
    assert code == "cooldown_without_dependency"


def test_every_fault_is_reported_at_once(tmp_path):
    text = HEADER + task(id="x", type="Nope") + task(id="y", params='{ room = "Atlantis" }')
    assert [code for code, _ in errors_of(write(tmp_path, text))] == ["unknown_task_type", "unknown_location"]


def test_a_pool_file_carries_soft_windows(tmp_path):
    path = tmp_path / "soft.toml"
    path.write_text(
        textwrap.dedent(
            """
            [robot]
            location = "Home"

            [[tasks]]
            type = "GoTo"
            owner = "Alice"
            latest_end_s = 600
            late_cost_per_min = 2
            latest_end_hard_s = 1800
            params = { room = "Lab" }

            [[subtasks]]
            id = "x.v"
            task_id = "x"
            type = "Visit"
            owner = "Bob"
            start_location = "Lobby"
            end_location = "Lobby"
            earliest_start_s = 0
            latest_end_s = 600
            priority = 1
            operation_s = 60
            late_cost_per_min = 1
            """
        )
    )
    pool = load_pool(path)
    soft = {s.id: (s.late_cost_per_min, s.latest_end_hard_s) for s in pool.subtasks}
    assert soft == {"t1.visit": (2, 1800), "x.v": (1, None)}
