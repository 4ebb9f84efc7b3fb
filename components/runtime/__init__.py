"""What every peer process shares: the mission clock, its configuration, the
Zenoh session, signal handling and the main loop.

- :mod:`.clock`   -- one mission clock for every peer (an epoch and a speed)
- :mod:`.config`  -- the strict base configuration of a peer, read from argv
- :mod:`.session` -- a Zenoh session from a JSON5 file in ``deploy/zenoh/`` with overrides
- :mod:`.peer`    -- the peer main loop: callbacks feed a queue, one thread does the work
"""
