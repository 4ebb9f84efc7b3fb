"""Bad input on purpose: broken payloads for every wire type, and ``opportune bench fuzz``.

- :mod:`.payloads` -- a valid example of each wire type and seeded ways to break it (no test library needed)
- :mod:`.bench`    -- send many of them to a running deployment over Zenoh; count answers, errors, crashes
"""
