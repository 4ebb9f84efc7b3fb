"""Which of the robot's pose topics says where it is, and when its silence means it is lost.

Nav2 robots publish two kinds of pose, which behave very differently:

- AMCL's ``amcl_pose`` (``geometry_msgs/msg/PoseWithCovarianceStamped``, in
  ``map``) comes only when its particle filter updates, and the filter
  updates only after the robot moved more than ``update_min_d`` (0.25 m by
  default) or turned more than ``update_min_a`` (0.2 rad): a robot standing
  still, waiting for its planner, a door or a recovery, may publish no
  ``amcl_pose`` for minutes;
- odometry on ``odom`` (``nav_msgs/msg/Odometry``) streams at the drivers'
  rate (tens of hertz) whether the robot moves or not, but drifts, and is in
  the ``odom`` frame, not ``map``.

So the position comes from ``amcl_pose`` once one was heard, or as soon as
AMCL is there (a publisher of ``amcl_pose`` on the ROS graph: its latched pose
is on its way, and odometry's, in another frame, would put the robot somewhere
else meanwhile); from ``odom`` only on a robot without AMCL (``auto``), or
when chosen.  *Any* pose, odometry included, says the robot is
still there.  The robot is lost when, during a move, it has been silent on
both for ``lost_after_s``, or when AMCL has said nothing for ``lost_after_s``
although odometry shows the robot moved more than ``amcl_moved_m`` since
AMCL's last pose (a filter that should have updated and did not: the
localization is lost).  A standing robot streaming odometry is not lost.

Pure: mission times in, verdicts out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

PoseSource = Literal["auto", "amcl_pose", "odom"]  # the config's choice
Topic = Literal["amcl", "odom"]  # where one pose came from


@dataclass
class PoseSources:
    choice: PoseSource = "auto"
    amcl_moved_m: float = 1.0
    heard_s: float | None = None  # the last pose of either topic (mission time)
    amcl_s: float | None = None  # the last amcl_pose
    odom_xy: tuple[float, float] | None = None  # the last odometry position (odom frame)
    odom_at_amcl: tuple[float, float] | None = None  # the odometry position when AMCL last spoke
    # the stamps (ROS time) of AMCL's last pose and of the odometry taken as odom_at_amcl: the odometry
    # stamped nearest AMCL's pose is its match, whichever of the two arrives first
    amcl_stamp: float | None = None
    odom_stamp: float | None = None
    match_gap: float = math.inf
    amcl_present: bool = False  # the ROS graph has a publisher of amcl_pose (the ROS side looks)

    def heard(self, topic: Topic, x: float, y: float, now: float, stamp_s: float | None = None) -> bool:
        """A pose from ``topic`` (``stamp_s``: its header's ROS time, if any): True when it is the
        robot's position, False when it only says the robot is there (odometry, once AMCL is the
        position's source)."""
        if topic == "amcl" and self.choice == "odom":
            return False  # not asked for (the ROS side does not subscribe to it then)
        position = self.positions(topic)
        self.heard_s = now
        stamp = stamp_s if stamp_s is not None and stamp_s > 0 else None
        if topic == "amcl":
            self.amcl_s, self.amcl_stamp = now, stamp
            self.odom_at_amcl = self.odom_xy  # the latest odometry, until one stamped nearer comes
            odom = self.odom_stamp
            self.match_gap = abs(odom - stamp) if stamp is not None and odom is not None else math.inf
            return position
        self.odom_xy, self.odom_stamp = (x, y), stamp
        if self.amcl_s is not None:
            gap = abs(stamp - self.amcl_stamp) if stamp is not None and self.amcl_stamp is not None else None
            if self.odom_at_amcl is None or (gap is not None and gap < self.match_gap):
                # odometry that began after AMCL's pose, or stamped nearer to it (it came after it)
                self.odom_at_amcl, self.match_gap = self.odom_xy, gap if gap is not None else math.inf
        return position

    def positions(self, topic: Topic) -> bool:
        """A pose from ``topic`` now would be the robot's position."""
        if topic == "amcl":
            return self.choice != "odom"
        return self.choice == "odom" or (self.choice == "auto" and self.amcl_s is None and not self.amcl_present)

    def by_amcl(self) -> bool:
        """The position comes from AMCL (heard, and chosen)."""
        return self.choice != "odom" and self.amcl_s is not None

    def lost(self, now: float, since_s: float, lost_after_s: float) -> str | None:
        """Why the robot is lost at ``now`` during a move that began at ``since_s`` (None: it is not)."""
        heard = max(self.heard_s, since_s) if self.heard_s is not None else since_s
        if now - heard > lost_after_s:
            topics = {"auto": "amcl_pose nor odom", "amcl_pose": "amcl_pose nor odom", "odom": "odom"}[self.choice]
            return (f"no pose from the robot for {now - heard:.0f} s of mission time ({topics}; lost_after_s is "
                    f"{lost_after_s:g}): the robot is lost")  # fmt: skip
        if not self.by_amcl() or self.amcl_s is None:
            return None
        quiet = now - max(self.amcl_s, since_s)
        moved = self.odom_moved()
        if quiet > lost_after_s and moved > self.amcl_moved_m:
            return (f"AMCL published no pose for {quiet:.0f} s of mission time while odometry says the robot "
                    f"moved {moved:.1f} m (more than amcl_moved_m, {self.amcl_moved_m:g} m, where AMCL would have "
                    "updated): the robot's localization is lost")  # fmt: skip
        return None

    def odom_moved(self) -> float:
        """Metres odometry shows the robot moved since AMCL's last pose (0 without odometry)."""
        if self.odom_xy is None or self.odom_at_amcl is None:
            return 0.0
        return math.dist(self.odom_xy, self.odom_at_amcl)
