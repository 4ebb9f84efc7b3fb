"""Peer configs (components/runtime/config.py): strict, nested ones too, saying where; a partial options table
overrides only what it names."""

from __future__ import annotations

import msgspec.inspect as mi
import pytest

from opportune.components.errors import InputError
from opportune.components.launcher.deployment import (
    CONFIG_TYPES,
    config_type,
    load_deployment,
    peer_config,
)
from opportune.components.navigation.peer import NavigationConfig
from opportune.components.runtime.config import PeerConfig, decode_config
from opportune.components.task.peer import TaskConfig
from tests.conftest import structs_in


def test_a_peer_config_is_strict_and_says_where():
    ok = decode_config(b'{"robot": "r", "name": "task", "options": {"gap": 0.1}}', TaskConfig)
    assert ok.options.gap == 0.1
    with pytest.raises(InputError) as exc:
        decode_config(b'{"robot": "r", "name": "task", "optoins": {}}', TaskConfig)
    assert "optoins" in str(exc.value)
    with pytest.raises(InputError) as exc:
        decode_config(b'{"robot": "r", "name": "t", "speed": -1}', PeerConfig)
    assert "$.speed" in str(exc.value)


def test_every_config_type_is_strict_nested_ones_too():
    for kind in [*CONFIG_TYPES, "layer"]:
        config = NavigationConfig if kind == "layer" else config_type(kind)
        for struct in structs_in(mi.type_info(config)):
            assert struct.forbid_unknown_fields, f"{config.__name__}: {struct.cls.__name__}"


def test_a_partial_options_table_overrides_only_what_it_names_and_an_unknown_option_is_refused(tmp_path):
    from opportune.components.errors import InputError

    base = 'robot = "r"\nrecord = false\n[[peers]]\nname = "task"\nkind = "task"\n'
    path = tmp_path / "d.toml"
    path.write_text(base + "config = { options = { time_limit_s = 5.0 } }\n")
    (task,) = load_deployment(path).file.peers

    options = peer_config(load_deployment(path), task, hub=0, speed=1).options  # type: ignore[attr-defined]
    assert (options.time_limit_s, options.gap) == (5.0, 0.05)  # the peer's gap kept, not the type's 0.0
    path.write_text(base + "config = { options = { time_limit = 2.0 } }\n")
    with pytest.raises(InputError) as err:
        load_deployment(path)
    (error,) = err.value.errors
    assert error.code == "invalid_field" and error.where.endswith("peers[0].config, options.time_limit"), error
