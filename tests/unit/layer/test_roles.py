"""Keys by role (components/layer/roles.py): a file's keys under the robot's namespace unless absolute, a config
naming only the roles the layer serves."""

from __future__ import annotations

import pytest

from opportune.components.errors import InputError
from opportune.components.layer.roles import key_problems, layer_keys, resolve
from opportune.components.navigation.peer import NavigationConfig
from opportune.components.runtime.config import decode_config
from opportune.components.subtask.peer import SubtaskConfig
from opportune.schemas import topics
from opportune.schemas.keys import Keys


def test_a_files_keys_are_under_the_robots_namespace_unless_absolute():
    assert resolve("r1", "data/nav/pose") == "opportune/r1/data/nav/pose"
    assert resolve("r1", "/data/nav/pose/") == "opportune/r1/data/nav/pose"
    assert resolve("r1", "opportune/{robot}/data/x") == "opportune/r1/data/x"
    assert resolve("r1", "opportune/fleet/data/x") == "opportune/fleet/data/x"
    keys = layer_keys("r1", {"below": "data/legs/goal"}, SubtaskConfig.uses())
    assert keys["below"] == "opportune/r1/data/legs/goal"
    assert keys["up"] == Keys("r1").of(topics.STATE) and keys["below_alive"] == "opportune/r1/alive/navigation"


def test_a_config_names_only_roles_the_layer_serves_and_real_key_expressions():
    assert key_problems({"up": "data/nav/pose"}, NavigationConfig.uses()) == []
    (unknown,) = key_problems({"sideways": "data/x"}, NavigationConfig.uses())
    assert unknown == "keys.sideways: unknown role; this layer serves above, up"
    (bad,) = key_problems({"up": "data//pose"}, NavigationConfig.uses())
    assert bad.startswith("keys.up: 'data//pose' is not a key expression") and ".rs" not in bad
    with pytest.raises(InputError) as err:
        decode_config(b'{"robot": "r", "name": "n", "keys": {"sideways": "x"}}', NavigationConfig)
    assert err.value.errors[0].code == "invalid_field" and "sideways" in err.value.errors[0].detail
