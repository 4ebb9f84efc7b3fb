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


def test_a_name_too_long_for_a_file_is_no_built_in_not_an_oserror():
    """``map = "xxx...x"`` (300 characters): the built-in's path is too long for a file name
    (ENAMETOOLONG), which came out of the loader as an OSError (``bench fuzz --files`` found it)."""
    from opportune.components.domain.building import find_map

    with pytest.raises(InputError) as info:
        find_map("x" * 300)
    [error] = info.value.errors
    assert error.code == "unknown_builtin" and "office" in error.detail and len(error.where) <= 80
