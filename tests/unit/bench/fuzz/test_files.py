"""``opportune bench fuzz --files`` (issue 14): broken pool, deployment, map,
recording and journal files, each to its loader: no crash, no hang, and every
refusal names the file (and, for a TOML file's content, the field or line)."""

from __future__ import annotations

import tomllib

import pytest

from opportune.components.bench.fuzz.files import KINDS, fuzz_files, toml_text
from opportune.components.domain.files import builtin
from tests.conftest import ROOT

# the checkout's recording: an installed package (as CI tests it) ships none
DEMO = ROOT / "recordings" / "demo.mcap"


def test_a_document_written_back_as_toml_reads_the_same():
    for path in sorted((builtin("") / "pools").glob("*.toml"))[:5]:
        doc = tomllib.loads(path.read_text())
        assert tomllib.loads(toml_text(doc)) == doc, path


@pytest.mark.parametrize("seed", [11, 12])
def test_broken_files_get_an_answer_that_names_the_place(seed, tmp_path):
    tallies = fuzz_files(250, seed, KINDS, timeout_s=20, folder=tmp_path, recording=DEMO)
    assert set(tallies) == set(KINDS) and all(t.tried for t in tallies.values())
    for kind, t in tallies.items():
        assert (t.crashes, t.hangs) == (0, 0), (kind, t.faults)
        assert t.answered == t.tried and t.named_file == t.refused, (kind, t)
        assert t.named_place == t.place_expected, (kind, t)
    assert sum(t.refused for t in tallies.values()) > 250 // 2  # most are refused (a recording is read in part)
