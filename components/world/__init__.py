"""The world: plays a scenario file (``deploy/scenarios/*.toml``) by submitting
requests to the user layer and publishing world changes on ``data/world``.

- :mod:`.scenario` -- the scenario file format and its loader
- :mod:`.core`     -- which events are due (pure)
- :mod:`.peer`     -- its Zenoh peer
"""
