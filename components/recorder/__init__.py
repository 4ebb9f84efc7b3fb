"""Recording the namespace to MCAP, replaying it, and looking at it.

- :mod:`.channels` -- pure: a Zenoh sample (key, encoding, payload) to an MCAP record and its channel
- :mod:`.writer`   -- the MCAP file: schemas, channels, zstd chunks, metadata, flushed often
- :mod:`.peer`     -- the recorder peer: callbacks only enqueue, a writer thread drains
- :mod:`.reading`  -- opening a recording (also one cut by a crash) with the official reader
- :mod:`.replay`   -- ``opportune replay``: publish a recording at its pace, or stand in for a peer
- :mod:`.check`    -- ``opportune replay --check``: re-solve every recorded request offline
- :mod:`.inspect`  -- ``opportune inspect``: what a recording holds
- :mod:`.plot`     -- ``opportune plot``: the schedule as a Gantt chart
- :mod:`.bench`    -- ``opportune bench recorder``: sustained rate with no loss
- :mod:`.commands` -- the CLI subcommands
"""
