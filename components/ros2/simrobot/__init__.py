"""The simulated ROS 2 robot: a real rclpy node in a process of its own that behaves
as a Nav2 robot does on Nav2's public interfaces, for the demo and the tests.

- :mod:`.motion` the pure core: goals taken, preempted, cancelled, driven
  straight between poses at a speed on ROS time; faults on demand (a goal
  aborted, the localization lost);
- :mod:`.node` the rclpy node: takes ``/goal_pose``, publishes the action
  status, serves ``cancel_goal``, publishes ``/amcl_pose`` and ``/odom``,
  follows ``/clock`` (``use_sim_time``), and serves an operation's
  ``std_srvs/srv/Trigger`` for each one it is told of;
- :mod:`.peer` the process, as the launcher starts it (docs/ros2.md).

It knows nothing of Opportune's keys: what it shares with the bridge is ROS 2 alone.
"""
