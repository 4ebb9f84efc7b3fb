"""The subtask layer: executes subtasks (a simulated robot by default) and
publishes the robot's generalized state upward.

- :mod:`.robot` -- the pure simulated robot (state in, state out)
- :mod:`.peer`  -- its Zenoh peer
"""
