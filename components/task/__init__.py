"""The task layer: owns the pool, asks the scheduler, dispatches subtasks
downward, tracks their completion from the states coming up, and reports the
pool upward.

- :mod:`.core` -- the pure pool and dispatch logic (state in, messages out)
- :mod:`.peer` -- its Zenoh peer
"""
