"""A ROS 2 robot under Opportune: the bridge to Nav2 in the navigation layer's slot.

The pure core (no ROS, no Zenoh, no clock) is unit-tested alone:

- :mod:`.poses` the pose table of a map (each location's x, y, yaw in the
  frame ``map``), read and checked like every data file;
- :mod:`.place` a robot's pose generalized to "at X" or "between X and Y,
  fraction f" along the route it drives;
- :mod:`.goals` Nav2's goal statuses (``action_msgs/msg/GoalStatusArray``)
  told apart: which goal is ours, which was preempted, what each outcome means;
- :mod:`.core` the bridge: Opportune's navigation goals and stops in, Nav2
  goals and cancels out, poses and statuses in, Opportune's poses out;
- :mod:`.markers` the plan as markers for RViz (described, not yet ROS messages);
- :mod:`.operations` an operation's ROS 2 service (``std_srvs/srv/Trigger``).

The ROS side is confined to :mod:`.node` (the rclpy node: every import of
``rclpy`` and of the message packages is there), :mod:`.peer` (the layer
process), and the simulated ROS 2 robot in :mod:`.simrobot`.  Nothing else in
Opportune imports them, so the core install needs no ROS (docs/ros2.md).
"""
