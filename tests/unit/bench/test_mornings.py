"""The bench's random mornings: seeded, written out as scenario files that
load back the same, and played in process to the end."""

from __future__ import annotations

from opportune.components.bench.mornings import MORNING, morning, scenario_toml
from opportune.components.bench.play import measure, play
from opportune.components.world.scenario import Submission, load_scenario


def test_a_seed_is_a_morning_and_a_morning_is_a_scenario_file(tmp_path):
    a, b = morning(7), morning(7)
    assert a.events == b.events and morning(8).events != a.events
    requests = [e for e in a.events if isinstance(e, Submission)]
    assert MORNING.requests[0] <= len(requests) <= MORNING.requests[1]
    path = tmp_path / "m7.toml"
    path.write_text(scenario_toml(a))
    back = load_scenario(path)
    assert back.events == a.events


def test_a_morning_plays_to_the_end_and_every_task_ends_done_or_cancelled_with_a_reason():
    p = play(morning(3))
    final = p.final()
    assert final and all(s.state in ("done", "cancelled", "rejected") for s in final.values())
    assert all(s.reason for s in final.values() if s.state != "done")
    m = measure(p)
    assert m.submitted == len(final) and m.done + m.cancelled + m.refused + m.owner_cancels == m.submitted
    assert m.solves > 0 and 0 < m.weighted_done <= 1


def test_an_unknown_policy_or_generator_is_said_naming_the_option_before_any_morning(capsys):
    """Exit 2 with the option and the known names on stderr, not a KeyError out of the first morning."""
    import argparse

    from opportune.components.bench import mornings_bench, policies_bench

    args = argparse.Namespace(seeds="1", repeat=1, label="x", policy="bogus", no_hindsight=True, out=None)
    assert mornings_bench.run(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --policy:") and "'bogus'" in err and "weighed" in err, err
    for option, value in (("policies", "slides,bogus"), ("generator", "bogus")):
        args = argparse.Namespace(missions=1, seed=1, policies="slides", generator="uniform", no_hindsight=True)
        setattr(args, option, value)
        assert policies_bench.run(args) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: --{option}:") and "bogus" in err and "known:" in err, err
