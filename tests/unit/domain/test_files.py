"""Built-in files found by name (components/domain/files.py): an unknown name lists the valid ones."""

from __future__ import annotations

import pytest

from opportune.components.errors import InputError


def test_unknown_built_in_names_list_the_valid_ones():
    from opportune.components.launcher.deployment import find_deployment
    from opportune.components.listing import pool_path
    from opportune.components.world.scenario import find_scenario

    for find, name, listed in (
        (find_deployment, "ofice", "office"),
        (find_scenario, "coffee_vip", "coffee_vip_first"),
        (pool_path, "coffe", "coffee"),
    ):
        with pytest.raises(InputError) as info:
            find(name)
        [error] = info.value.errors
        assert (
            error.code == "unknown_builtin" and listed in error.detail and "site-packages" not in error.detail
        )
    assert pool_path("coffee").name == "coffee.toml"  # solve finds built-in pools as up finds deployments
