"""The robot's world as data: the building map, the task catalog, pool files.

Pure code: no Zenoh, no clock.  Data files live in ``deploy/``.
"""
