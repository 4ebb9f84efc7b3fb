"""The fleet layer: one user layer over several robots (docs/fleet.md).

- :mod:`.core` -- the pure part: check and name a request, price it from a
  robot's two solves, rank the robots, follow each task and decide its moves
- :mod:`.peer` -- the Zenoh peer: ``srv/user`` of the fleet's namespace, the
  robots' ``srv/tasks`` (quotes), ``srv/solve`` and ``srv/user``, their
  ``data/status/*``; publishes ``data/assignments`` and ``data/status/*``
- :mod:`.bench` -- ``opportune bench fleet``
"""
