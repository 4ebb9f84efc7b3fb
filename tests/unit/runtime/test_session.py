"""Zenoh configurations (components/runtime/session.py): the shipped ones load with overrides; the router and host
profiles retry and notice a cut soon. No session is opened."""

from __future__ import annotations

import pytest

from opportune.components.errors import InputError
from opportune.components.runtime.session import zenoh_config


def test_the_router_and_host_profiles_retry_and_notice_a_cut_soon():
    router, host = zenoh_config("router"), zenoh_config("host", connect=["tcp/10.0.0.1:7447"])
    assert router.get_json("mode") == '"router"' and host.get_json("mode") == '"router"'
    assert host.get_json("connect/timeout_ms") == "-1"  # never give up on the router
    assert '"period_max_ms":1000' in host.get_json("connect/retry").replace(" ", "")
    for conf in (router, host):
        assert conf.get_json("transport/link/tx/lease") == "2000"


def test_the_shipped_zenoh_configs_load_with_overrides():
    conf = zenoh_config("peer", listen=["tcp/127.0.0.1:0"], connect=["tcp/127.0.0.1:7460"])
    assert "7460" in conf.get_json("connect/endpoints")
    assert conf.get_json("scouting/multicast/enabled") == "false"
    with pytest.raises(InputError):
        zenoh_config("nope.json5")


@pytest.mark.parametrize("profile", ["peer", "client", "router", "host"])
def test_shared_memory_is_off_in_the_shipped_profiles(profile: str):
    # a peer that restarts leaves its 16 MiB pool mapped in every peer that heard it (the soak's steps)
    conf = zenoh_config(profile, connect=["tcp/10.0.0.1:7447"])
    assert conf.get_json("transport/shared_memory/enabled") == "false"


def test_a_profile_that_names_shared_memory_keeps_its_own_setting(tmp_path):
    own = tmp_path / "own.json5"
    own.write_text('{ mode: "peer", transport: { shared_memory: { enabled: true } } }', encoding="utf-8")
    assert zenoh_config(str(own)).get_json("transport/shared_memory/enabled") == "true"
    override = zenoh_config("peer", overrides={"transport/shared_memory/enabled": True})
    assert override.get_json("transport/shared_memory/enabled") == "true"


def test_only_the_secure_client_profile_is_known_to_the_peers_by_its_certificate():
    """``opportune observe`` skips the snapshot its role may not ask for only where the peers hold
    it to its role: under mutual TLS (``secure-client``). Under ``password-client`` any name but
    ``client`` may ask anything, and it asked, and got its snapshot."""
    from opportune.components.runtime.session import known_by_certificate

    assert known_by_certificate("secure-client")
    assert not known_by_certificate("password-client")
    assert not known_by_certificate("client")
