"""Launching a deployment (``opportune up``, ``opportune demo``) and the client
commands against a running one (``submit``, ``cancel``, ``status``).

- :mod:`.deployment` -- the deployment file (``deploy/*.toml``) and each peer's config
- :mod:`.launch`     -- the peers as processes: start, wait for readiness, stream, stop
- :mod:`.demo`       -- ``opportune demo``: the timeline and the summary
- :mod:`.client`     -- ``submit``, ``cancel``, ``status``
- :mod:`.commands`   -- the CLI subcommands
"""
