"""The user layer: takes requests and cancellations from people and programs,
validates them, hands accepted tasks to the task layer and reports each
task's status.

- :mod:`.core` -- validation and statuses (pure)
- :mod:`.peer` -- its Zenoh peer
"""
