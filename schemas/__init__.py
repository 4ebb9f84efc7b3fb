"""Every message that crosses the wire, as typed msgspec Structs.

One module per concern:

- :mod:`.common`   -- shared field types (mission time, names) and the error record
- :mod:`.map`      -- locations and travel edges of a building
- :mod:`.task`     -- task requests, tasks and their subtasks (the slides' attribute table)
- :mod:`.state`    -- the robot's generalized state and the world parameters it carries
- :mod:`.events`   -- opportunities and failures, domain or specific
- :mod:`.schedule` -- a schedule: which subtask runs when
- :mod:`.solve`    -- the scheduler's request and reply, with the solution types
- :mod:`.status`   -- task statuses reported to users
- :mod:`.commands` -- subtask commands sent down to the subtask layer
- :mod:`.requests` -- the user layer's and the task layer's services
- :mod:`.pool`     -- the task layer's pool as it reports it upward, and its snapshot
- :mod:`.world`    -- world changes a scenario plays to the simulated robot
- :mod:`.navigation` -- goals down to the navigation layer, its poses up
- :mod:`.operations` -- operations handed to the layer below (a ROS 2 robot's services)
- :mod:`.ros2`     -- what the ROS 2 bridge sent a robot and heard from it (recorded)
- :mod:`.keys`     -- the one place that builds key expressions

Times are integers in seconds of *mission time* (seconds since the mission's
epoch) and every field that carries a quantity says its unit (``_s``).
"""
