"""The wire contract (schemas/topics.py): the built-in layers' roles agree with the table, and the key table in
docs/architecture.md is the table's."""

from __future__ import annotations

from opportune.components.launcher.deployment import CONFIG_TYPES, config_type
from opportune.components.layer.roles import WRITES
from opportune.schemas import topics
from tests.conftest import ROOT


def test_the_layers_roles_agree_with_the_topic_table():
    """Each built-in peer kind writes only what its rows say it writes, and reads what they say it reads."""
    for kind in CONFIG_TYPES:
        config = config_type(kind)
        for role, use in getattr(config, "ROLES", {}).items():
            topic = use.topic
            if use.how == "watch":
                continue
            side = topic.writers if use.how in WRITES else topic.readers
            assert kind in side, f"{kind}.{role} {use.how}s {topic.name}, but the table lists {side}"


def test_the_key_table_in_the_architecture_doc_is_the_topic_tables():
    text = (ROOT / "docs" / "architecture.md").read_text()
    begin, end = "<!-- topics: begin (made by opportune schema) -->\n", "<!-- topics: end -->"
    assert begin in text and end in text
    assert text.split(begin, 1)[1].split(end, 1)[0] == topics.markdown(), "run `opportune schema`"


def test_a_key_with_a_newline_in_it_is_no_topics_key():
    # "$" alone matched before a last newline: "data/schedule\n" was taken for the schedule's key
    assert topics.topic_of("data/schedule") is topics.SCHEDULE
    assert topics.topic_of("data/schedule\n") is None
    assert topics.topic_of("data/status/t1") is topics.STATUS
    assert topics.topic_of("data/status/t\n1") is None and topics.topic_of("data/status/t1\n") is None
    assert topics.key_matches("data/**", "data/a/b") and not topics.key_matches("data/**", "data/a\n/b")
