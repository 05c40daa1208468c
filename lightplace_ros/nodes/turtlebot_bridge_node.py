"""Turtlebot2 bridge: serves the simulator's motion interface on a real Kobuki base.

- action ``go_to_cell`` (lightplace_msgs/GoToCell), as the sim node, for any free cell: the
  bridge routes from the cell it stands in over free cells (``core.field.grid_route``: one-cell
  moves clear of every obstacle and of the cells it found blocked) and drives the route cell
  centre by cell centre with the rotate-then-drive controller of ``core.field.go_to_cell``
  (tolerances, speed limits, ``goal_timeout`` per move, stall detection per cell), with the
  distance left along the route as feedback; then it publishes ``robot_pose`` (CellPose,
  history) tagged with the goal's step, which is what the light-sensor ingestion waits for;
  every pose it receives goes out at once on ``robot/pose`` (geometry_msgs/PoseStamped in the
  grid frame, for viewers);
- the mission starts where the robot stands: the cell of its first pose is the step-0 pose. A
  robot off the grid or in an obstacle cell is an error (logged, on ``/diagnostics``) and every
  goal is aborted with it until the robot stands on a free cell;
- pose: ``pose_source`` ``odom`` (nav_msgs/Odometry on ``odom``, frame ``odom_frame``),
  ``amcl_pose`` (geometry_msgs/PoseWithCovarianceStamped on ``amcl_pose``, frame
  ``map_frame``; AMCL publishes seldom, so odometry carries the pose between its corrections,
  ``core.field.pose_source.OdometryCorrection``) or ``mocap`` (geometry_msgs/PoseStamped on ``pose``, frame ``map_frame``). The
  grid sits in that frame: world point p is at ``grid_origin + Rot(grid_yaw) p``. Lightplace
  messages are in the grid's own frame, ``grid``; the bridge publishes the static transform
  pose frame -> ``grid`` on ``/tf_static`` (tf2_msgs/TFMessage, transient local, as tf2's
  static broadcaster does), so RViz puts the grid under the robot. A pose that jumps farther
  than ``pose_jump_threshold`` faster than ``pose_jump_speed`` (a driver restart resets
  odometry; AMCL relocalises) stops the robot and aborts the goal (or the next one) saying so;
- safety, from the Kobuki driver: ``events/bumper``, ``events/cliff``, ``events/wheel_drop``
  (kobuki_ros_interfaces) stop the robot at once (a zero Twist from the event's callback),
  abort the goal with the reason ("bumper: centre") and mark the cell it was driving into
  blocked (routes avoid it; kept in the checkpoint; named in the result). After a bump only,
  it backs straight up ``backoff_distance`` when the cell behind is free. Goals are refused
  while a cliff is seen or a wheel is dropped. ``sensors/core`` (SensorState): a battery below
  ``battery_warn_v`` is a WARN, below ``battery_critical_v`` the next goal is refused;
- out: ``commands/velocity`` (geometry_msgs/Twist); every problem is on ``/diagnostics``.
- a pose gap is no failure: a pose older than ``odom_timeout`` stops the robot, and the goal
  (or one that comes meanwhile) waits up to ``pose_wait`` for the pose to come back (a Kobuki
  driver restart, a USB hiccup, a starved CPU; WARN "no pose for N s, waiting" on
  ``/diagnostics``), then drives on from where the pose says the robot is, the time waited
  counting towards neither ``goal_timeout`` nor ``stall_timeout``
  (``core.field.pose_source.PoseWait``).
Failure outcomes (the goal is aborted, the robot stopped, the message says which and the
result's ``reason`` code, GoToCell.action's constants, says it to the clients): ``timeout``
(TIMEOUT), ``blocked`` (no progress for ``stall_timeout``: BLOCKED), no pose (none for
``pose_wait``: POSE_GAP), a safety event (BUMPER, CLIFF, WHEEL_DROP), a pose jump (POSE_JUMP), a
goal cell that is not free or blocked (NOT_FREE), no route (NO_ROUTE), or a goal while another
one runs, the battery critical or no start pose (REJECTED); an arrival is REACHED, a cancel
CANCELED. The planner then pauses the mission with that message. A goal repeating a step
already arrived at succeeds at once; one repeating the goal under way (its client restarted)
gets the outcome of that drive. Cancel: the robot stops (a zero Twist on the next control
tick) and the goal ends canceled, its result naming the cell the robot stopped nearest to.
Stopping the node (SIGINT/SIGTERM) sends a zero Twist first.

Restart: with ``checkpoint_file`` the bridge saves every pose it publishes (before publishing),
the arrived steps and the blocked cells; a restarted bridge publishes the saved poses again
with their original stamps (the step-0 pose's stamp names the run for every other node) and
starts new goals from the cell its pose now shows.
"""
from __future__ import annotations

import math

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, TransformStamped, Twist
from kobuki_ros_interfaces.msg import BumperEvent, CliffEvent, SensorState, WheelDropEvent
from nav_msgs.msg import Odometry
from rclpy.action import ActionServer, CancelResponse
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from tf2_msgs.msg import TFMessage

from lightplace_msgs.action import GoToCell
from lightplace_msgs.msg import CellPose

from lightplace_ros import conversions
from lightplace_ros.core.checkpoint import save_checkpoint
from lightplace_ros.core.field.go_to_cell import (Backoff, Command, ControllerParams, Outcome,
                                                  RouteController)
from lightplace_ros.core.field.grid_route import NoRoute, grid_path
from lightplace_ros.core.field.pose_source import (DRIVE, LOST, SOURCES, WAIT, JumpDetector,
                                                  OdometryCorrection, PoseWait, yaw_of)
from lightplace_ros.core.field.safety import (Hazards, battery_volts, behind_is_free,
                                              check_battery_limits)
from lightplace_ros.nodes._goals import RESULT_TIMEOUT_S
from lightplace_ros.core.node_rules import RULES, rule
from lightplace_ros.nodes._spin import ParameterError, declare, run_node
from lightplace_ros.nodes.diagnostics import ERROR, OK, WARN, NodeDiagnostics
from lightplace_ros.nodes.mission_parameters import (declare_checkpoint, declare_double,
                                                     declare_grid_frame,
                                                     declare_mission_parameters)
from lightplace_ros.nodes.qos import HISTORY, LATCHED

#: no pose this long after the start: a WARN (the watcher of ``lightplace field`` shows it),
#: said again this often while none comes (s)
NO_POSE_WARN_S = 3.0
NO_POSE_REPEAT_S = 10.0

#: the frame lightplace messages are expressed in: the grid's (world coordinates)
KOBUKI_MAX_SPEED = 0.7     # m/s: a pose moving faster than this jumped
EVENTS_QOS = 100           # the Kobuki driver's event publishers' depth
#: a route's end -> the goal result's reason code
ROUTE_REASONS = {Outcome.ARRIVED: GoToCell.Result.REACHED, Outcome.TIMEOUT: GoToCell.Result.TIMEOUT,
                 Outcome.BLOCKED: GoToCell.Result.BLOCKED}


class TurtlebotBridgeNode(Node):
    def __init__(self, **node_options):
        super().__init__("lightplace_turtlebot_bridge", **node_options)
        settings, scenario = declare_mission_parameters(self)
        self.world = scenario.world
        self.frame = declare_grid_frame(self)
        self.source = declare(self, "pose_source", "odom",
                              rule=rule("turtlebot_bridge", "pose_source"),
                              description="where the robot's pose comes from: odom (odometry), amcl_pose (AMCL, odometry "
                              "between its corrections) or mocap (motion capture on pose)")
        odom_frame = declare(self, "odom_frame", "odom",
                             rule=rule("turtlebot_bridge", "odom_frame"),
                             description="frame of the odometry poses (pose_source odom): the "
                             "grid sits in it")
        map_frame = declare(self, "map_frame", "map", rule=rule("turtlebot_bridge", "map_frame"),
                            description="frame of the amcl_pose and "
                            "mocap poses: the grid sits in it")
        self.pose_frame = odom_frame if self.source == "odom" else map_frame
        self.params = self._controller_params()
        ruled = RULES["turtlebot_bridge"]
        rate = declare_double(self, "control_rate_hz", 20.0, "control loop rate (Hz)",
                              rule=ruled["control_rate_hz"])
        self.pose_timeout = declare_double(self, "odom_timeout", 1.0,
                                           "a pose older than this is stale (s)",
                                           rule=ruled["odom_timeout"])
        self.pose_wait = declare_double(
            self, "pose_wait", 10.0, "a goal whose pose stops coming (older than odom_timeout: "
            "the robot stops) waits this long after the last pose for it to come back, then "
            "fails (s; a Kobuki driver restart takes a few)", rule=ruled["pose_wait"])
        self.backoff_distance = declare_double(
            self, "backoff_distance", 0.05, "after a bump, back up this far when the cell "
            "behind is free (m); 0 = never", rule=ruled["backoff_distance"])
        self.backoff_speed = declare_double(self, "backoff_speed", 0.1,
                                            "speed of the back-off (m/s)",
                                            rule=ruled["backoff_speed"])
        self.battery_warn = declare_double(self, "battery_warn_v", 14.0,
                                           "battery below this: WARN on /diagnostics (V)",
                                           rule=ruled["battery_warn_v"])
        self.battery_critical = declare_double(self, "battery_critical_v", 13.2,
                                               "battery below this: no new goal (V)",
                                               rule=ruled["battery_critical_v"])
        try:
            check_battery_limits(self.battery_warn, self.battery_critical)
            self.jumps = JumpDetector(
                declare_double(self, "pose_jump_threshold", 0.3,
                               "a pose moving farther than this at once jumped (m)",
                               rule=ruled["pose_jump_threshold"]),
                declare_double(self, "pose_jump_speed", KOBUKI_MAX_SPEED,
                               "... and faster than this (m/s; the base's top speed, times "
                               "the stand-in's time_scale in a rehearsal)",
                               rule=ruled["pose_jump_speed"]))
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        self.checkpoint_file, saved = declare_checkpoint(self)
        saved = saved or {}
        self.pose_texts: list[str] = list(saved.get("poses", []))   # published, in step order
        self.arrived: dict[int, int] = {int(k): v for k, v in saved.get("arrived", {}).items()}
        self.blocked: set[int] = set(saved.get("blocked", []))
        self.pose: tuple[float, float, float] | None = None      # grid frame
        self.pose_time = None
        self.cell: int | None = None
        self.start_error: str | None = None
        self.hazards = Hazards()
        self.battery: float | None = None
        self.problem: str | None = None           # the last stop's reason, until an arrival
        self.jump_message: str | None = None      # a jump no goal was aborted with yet
        self.route: RouteController | None = None
        self.gap: PoseWait | None = None          # the running goal's wait for a pose
        self.waiting: tuple | None = None         # (goal handle, PoseWait, Future): no pose yet
        self.gap_message: str | None = None       # WARN while a goal waits for a pose
        self.backoff: Backoff | None = None
        self.halt_message = ""
        self.halt_code = GoToCell.Result.UNKNOWN
        self.goal_handle = None
        self.done: Future | None = None
        self.cmd_pub = self.create_publisher(Twist, "commands/velocity", 10)
        self.pose_pub = self.create_publisher(CellPose, "robot_pose", HISTORY)
        self.live_pose_pub = self.create_publisher(PoseStamped, "robot/pose", 10)
        self._subscribe_pose()
        self.create_subscription(BumperEvent, "events/bumper", self.on_bumper, EVENTS_QOS)
        self.create_subscription(CliffEvent, "events/cliff", self.on_cliff, EVENTS_QOS)
        self.create_subscription(WheelDropEvent, "events/wheel_drop", self.on_wheel_drop,
                                 EVENTS_QOS)
        self.create_subscription(SensorState, "sensors/core", self.on_sensors, EVENTS_QOS)
        self._action = ActionServer(self, GoToCell, "go_to_cell", self.on_goal,
                                    cancel_callback=self.on_cancel, result_timeout=RESULT_TIMEOUT_S)
        self.create_timer(1.0 / rate, self.on_control)
        # no pose yet (no Kobuki driver, another ROS domain): a WARN line and on /diagnostics
        # within NO_POSE_WARN_S, repeated every NO_POSE_REPEAT_S while it lasts
        self.started_at, self.no_pose_message, self._no_pose_said = self._now(), None, None
        self.create_timer(1.0, self._check_first_pose)
        self.refused = {"goal": 0}    # goals aborted before the robot moved
        self.diagnostics = NodeDiagnostics(self, lambda: {
            "step": max(self.arrived, default=0), "cell": self.cell,
            "blocked cells": " ".join(map(str, sorted(self.blocked))),
            "battery (V)": self.battery}, self.refused)
        self._publish_grid_transform()
        for text in self.pose_texts:
            self.pose_pub.publish(conversions.message_from_text(text, CellPose))
        resumed = (f"; resumed from {self.checkpoint_file}: {len(self.pose_texts)} poses "
                   f"published again" if self.pose_texts else "")
        self.get_logger().info(
            f"bridge for level {scenario.level.name}: pose from '{self.source}' in "
            f"'{self.pose_frame}', grid origin ({self.frame.x}, {self.frame.y}) yaw "
            f"{self.frame.yaw}; the mission starts at the robot's cell{resumed}")

    def _controller_params(self) -> ControllerParams:
        defaults = ControllerParams()
        values = {}
        for name, description in (
                ("position_tolerance", "arrived within this distance of the cell centre (m)"),
                ("heading_tolerance", "rotate in place above this heading error (rad)"),
                ("drive_heading_limit", "while driving, stop and rotate above this (rad)"),
                ("max_linear", "linear speed limit (m/s)"), ("max_angular", "turn rate limit (rad/s)"),
                ("min_angular", "slowest in-place turn rate (rad/s)"),
                ("k_linear", "distance gain (1/s)"), ("k_angular", "heading gain (1/s)"),
                ("stall_timeout", "no progress for this long -> blocked (s)"),
                ("stall_distance", "distance decrease that counts as progress (m)"),
                ("stall_angle", "heading-error decrease that counts as progress (rad)")):
            values[name] = declare_double(self, name, getattr(defaults, name), description,
                                          rule=RULES["turtlebot_bridge"].get(name))
        values["timeout"] = declare_double(self, "goal_timeout", defaults.timeout,
                                           "a goal fails when not reached within this long "
                                           "per move of its route (s)",
                                           rule=rule("turtlebot_bridge", "goal_timeout"))
        try:
            return ControllerParams(**values).validate()
        except ValueError as exc:
            raise ParameterError(str(exc)) from None

    # --- frames and the pose ----------------------------------------------------------------
    def _publish_grid_transform(self) -> None:
        t = TransformStamped()
        t.header.stamp = self.get_clock().now().to_msg()
        t.header.frame_id, t.child_frame_id = self.pose_frame, conversions.FRAME_ID
        t.transform.translation.x, t.transform.translation.y = self.frame.x, self.frame.y
        t.transform.rotation.z = math.sin(self.frame.yaw / 2.0)
        t.transform.rotation.w = math.cos(self.frame.yaw / 2.0)
        self.tf_pub = self.create_publisher(TFMessage, "/tf_static", LATCHED)
        self.tf_pub.publish(TFMessage(transforms=[t]))

    def _subscribe_pose(self) -> None:
        topic = SOURCES[self.source][0]
        if self.source == "odom":
            self.create_subscription(Odometry, topic,
                                     lambda m: self.on_pose(m.header, m.pose.pose), 10)
        elif self.source == "amcl_pose":
            # AMCL publishes seldom: odometry carries the pose between its corrections
            fused = OdometryCorrection()
            self.create_subscription(PoseWithCovarianceStamped, topic,
                                     lambda m: fused.on_map_pose(_planar(m.pose.pose)), 10)
            self.create_subscription(Odometry, "odom", lambda m: self._on_corrected(
                m.header.stamp, fused.on_odom(_planar(m.pose.pose))), 10)
        else:
            self.create_subscription(PoseStamped, topic,
                                     lambda m: self.on_pose(m.header, m.pose), 10)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_pose(self, header, pose) -> None:
        if header.frame_id and header.frame_id != self.pose_frame:
            self.get_logger().warning(f"pose in frame '{header.frame_id}', expected "
                                      f"'{self.pose_frame}'", throttle_duration_sec=10.0)
        self._on_planar_pose(header.stamp, _planar(pose))

    def _on_corrected(self, stamp, pose: tuple[float, float, float] | None) -> None:
        """An odometry pose corrected into the map frame (None: no AMCL pose yet)."""
        if pose is not None:
            self._on_planar_pose(stamp, pose)

    def _check_first_pose(self) -> None:
        if self.pose is not None:
            return
        now = self._now()
        waited = now - self.started_at
        if waited < NO_POSE_WARN_S or (self._no_pose_said is not None
                                       and now - self._no_pose_said < NO_POSE_REPEAT_S):
            return
        self._no_pose_said = now
        self.no_pose_message = (f"waiting for the robot's pose: none on '{self._pose_topic()}' "
                                f"for {waited:.0f} s (is the Kobuki driver running, in this "
                                f"ROS domain?)")
        self.get_logger().warning(self.no_pose_message)
        self._update_status()

    def _on_planar_pose(self, stamp, pose: tuple[float, float, float]) -> None:
        """A pose (x, y, yaw) of the pose frame, stamped ``stamp``."""
        now = self._now()
        if self.no_pose_message:
            self.no_pose_message = None
            self.get_logger().info(f"pose on '{self._pose_topic()}' arrived")
            self._update_status()
        self.pose = self.frame.to_grid(*pose)
        self.pose_time = now
        self.live_pose_pub.publish(conversions.pose_stamped_to_msg(*self.pose, stamp))
        stamp = stamp.sec + stamp.nanosec * 1e-9
        jump = self.jumps.update(self.pose[0], self.pose[1], stamp or now)
        if not self.pose_texts:
            self._locate_start()
        elif self.cell is None:
            self.cell = self._nearest_cell()
            self.get_logger().info(f"robot at cell {self.cell}")
        if jump is not None:
            self._on_jump(jump)

    def _nearest_cell(self) -> int:
        return self.world.nearest_cell(self.pose[:2])

    def _locate_start(self) -> None:
        """The mission starts at the robot's cell: publish it as step 0 once it is free."""
        x, y, _ = self.pose
        cell = self._nearest_cell()
        if not self.world.in_workspace((x, y)):
            x0, y0, x1, y1 = self.world.bounds
            problem = (f"the robot at ({x:.2f}, {y:.2f}) m in the grid frame is off the grid "
                       f"({x0:g}..{x1:g} x {y0:g}..{y1:g} m): put it on a free cell or fix "
                       f"grid_origin_x/y and grid_yaw")
        elif not self.world.free_mask[cell]:
            problem = (f"the robot stands in cell {cell}, inside an obstacle: put it on a free "
                       f"cell")
        else:
            problem = None
        if problem is not None:
            if problem != self.start_error:
                self.get_logger().error(problem)
                self.start_error = problem
                self._update_status()
            return
        self.cell, self.start_error = cell, None
        self._publish_pose(cell, 0)
        self._update_status()

    def _publish_pose(self, cell: int, step: int) -> None:
        pose = conversions.cell_pose_to_msg(self.world, cell, step,
                                            self.get_clock().now().to_msg())
        self.pose_texts.append(conversions.message_to_text(pose))
        self._save()   # before it goes out: a restarted bridge publishes it again
        self.pose_pub.publish(pose)

    def _save(self) -> None:
        if self.checkpoint_file:
            save_checkpoint(self.checkpoint_file, {
                "poses": self.pose_texts, "arrived": {str(k): v for k, v in self.arrived.items()},
                "blocked": sorted(self.blocked)})

    def _pose_stale(self) -> bool:
        return self.pose is None or self._now() - self.pose_time > self.pose_timeout

    def _on_jump(self, distance: float) -> None:
        x, y, _ = self.pose
        message = (f"pose jumped {distance:.2f} m: driver restart or relocalisation? The robot "
                   f"is now taken to be at ({x:.2f}, {y:.2f}) m, cell {self._nearest_cell()}: "
                   f"check it stands there before resuming")
        self.get_logger().error(message)
        if not self._halt(message, mark_blocked=False, code=GoToCell.Result.POSE_JUMP):
            self.jump_message = message     # the next goal is aborted with it

    # --- safety -----------------------------------------------------------------------------
    def on_bumper(self, msg: BumperEvent) -> None:
        reason = self.hazards.on_bumper(msg.bumper, msg.state == BumperEvent.PRESSED)
        if reason is not None:
            self._halt(reason, back_off=True, code=GoToCell.Result.BUMPER)

    def on_cliff(self, msg: CliffEvent) -> None:
        self._on_latched(self.hazards.on_cliff(msg.sensor, msg.state == CliffEvent.CLIFF),
                         GoToCell.Result.CLIFF)

    def on_wheel_drop(self, msg: WheelDropEvent) -> None:
        self._on_latched(self.hazards.on_wheel_drop(msg.wheel, msg.state == WheelDropEvent.DROPPED),
                         GoToCell.Result.WHEEL_DROP)

    def _on_latched(self, reason: str | None, code: int) -> None:
        if reason is None:
            self._update_status()      # cleared: goals are accepted again
        else:
            self._halt(reason, code=code)

    def on_sensors(self, msg: SensorState) -> None:
        volts = battery_volts(msg.battery)
        before = self._battery_level()
        self.battery = volts
        if self._battery_level() != before:
            self._update_status()

    def _battery_level(self):
        if self.battery is None or self.battery >= self.battery_warn:
            return OK
        return WARN if self.battery >= self.battery_critical else ERROR

    def _halt(self, reason: str, back_off: bool = False, mark_blocked: bool = True,
              code: int = GoToCell.Result.UNKNOWN) -> bool:
        """Stop now; end the running goal with ``reason`` and its ``code`` (after backing off
        from a bump where safe). False when no goal was running."""
        self.cmd_pub.publish(Twist())
        self.problem = reason
        self.get_logger().error(f"{reason}: robot stopped")
        self._update_status()
        route = self.route
        if route is None or self.done is None or self.done.done() or self.backoff is not None:
            return False
        message = f"{reason}: stopped"
        ahead = route.cell_ahead
        if mark_blocked and ahead != self._nearest_cell() and ahead not in self.blocked:
            self.blocked.add(ahead)
            self._save()
            message += f"; cell {ahead} marked blocked"
        x, y, yaw = self.pose
        if back_off and self.backoff_distance > 0 and behind_is_free(
                self.world, x, y, yaw, self.backoff_distance, self.blocked):
            self.backoff = Backoff(x, y, self.backoff_distance, self.backoff_speed, self._now())
            self.halt_message, self.halt_code = message, code
        else:
            self.done.set_result((False, message, code))
        return True

    def _update_status(self) -> None:
        problems = []
        if self.start_error:
            problems.append((ERROR, self.start_error))
        if self.hazards.refusal():
            problems.append((ERROR, f"{self.hazards.refusal()}: no goals until it clears"))
        if self.problem:
            problems.append((ERROR, self.problem))
        if self.gap_message:
            problems.append((WARN, self.gap_message))
        if self.no_pose_message:
            problems.append((WARN, self.no_pose_message))
        level = self._battery_level()
        if level != OK:
            problems.append((level, f"battery {'low' if level == WARN else 'critical'}: "
                                    f"{self.battery:.1f} V"))
        level = max((lv for lv, _ in problems), default=OK)
        message = "; ".join(text for _, text in problems) or "running"
        if (level, message) != (self.diagnostics.level, self.diagnostics.message):
            self.diagnostics.set(level, message)

    # --- goals ----------------------------------------------------------------------------
    @staticmethod
    def on_cancel(_goal_handle) -> CancelResponse:
        return CancelResponse.ACCEPT     # on_control stops the robot and ends the goal

    def _refusal(self, goal) -> tuple[str, int] | None:
        """Why ``goal`` cannot start, and the reason code (None: it can)."""
        reason = GoToCell.Result
        if self.start_error:
            return self.start_error, reason.REJECTED
        if self.hazards.refusal():
            return (f"{self.hazards.refusal()}: the base is not safe to drive",
                    reason.WHEEL_DROP if self.hazards.dropped else reason.CLIFF)
        if self._battery_level() == ERROR:
            return (f"battery critical: {self.battery:.1f} V < {self.battery_critical:g} V: "
                    f"charge the base", reason.REJECTED)
        if self.jump_message:
            message, self.jump_message = self.jump_message, None
            return message, reason.POSE_JUMP
        if not 0 <= goal.cell < self.world.n_cells or not self.world.free_mask[goal.cell]:
            return f"cell {goal.cell} is not a free cell of the grid", reason.NOT_FREE
        if goal.cell in self.blocked:
            return (f"cell {goal.cell} is blocked (the robot was stopped driving into it)",
                    reason.NOT_FREE)
        if self.route is not None:
            return "another goal is still running", reason.REJECTED
        return None

    async def on_goal(self, goal_handle):
        goal = goal_handle.request
        result = GoToCell.Result(cell=-1 if self.cell is None else self.cell)
        if self.arrived.get(goal.step) == goal.cell:
            # a restarted planner repeating a goal it sent before dying: already there
            result.success, result.cell = True, goal.cell
            result.message, result.reason = f"step {goal.step} already done", result.REACHED
            goal_handle.succeed()
            return result
        running = self.goal_handle
        if running is not None and (running.request.step, running.request.cell) == \
                (goal.step, goal.cell):
            # a restarted planner or survey repeating the goal under way: the drive answers both
            success, message, code = await self.done
            result.success, result.message, result.reason = success, message, code
            result.cell = int(goal.cell) if success else self._nearest_cell()
            goal_handle.succeed() if success else goal_handle.abort()
            return result
        refused = await self._wait_for_pose(goal_handle) if self._pose_stale() else None
        path = []
        refused = refused or self._refusal(goal)
        if refused is None:
            try:
                path = grid_path(self.world, self.cell, goal.cell, self.blocked - {self.cell})
            except NoRoute as exc:
                refused = (f"{exc} (blocked cells: {sorted(self.blocked) or 'none'})",
                           result.NO_ROUTE)
        if refused is not None:
            reason, result.reason = refused
            if goal_handle.is_cancel_requested:
                result.reason = result.CANCELED
            result.message = reason
            self.get_logger().error(f"goal of step {goal.step} aborted: {reason}")
            self.refused["goal"] += 1
            goal_handle.canceled() if goal_handle.is_cancel_requested else goal_handle.abort()
            return result
        self.route = RouteController([tuple(self.world.cell_centres[c]) for c in path], path,
                                     self._now(), self.params)
        self.gap = PoseWait(self.pose_timeout, self.pose_wait, self._now())
        self.goal_handle, self.done = goal_handle, Future()
        success, message, code = await self.done
        result.reason = code
        self.route = self.goal_handle = self.gap = None
        if success:
            self.cell = self.arrived[goal.step] = int(goal.cell)
            self.problem = None
            self._publish_pose(self.cell, goal.step)
            self._update_status()
            result.success, result.cell, result.message = True, self.cell, message
            goal_handle.succeed()
            return result
        self.cell = self._nearest_cell()
        result.cell, result.message = self.cell, message
        if goal_handle.is_cancel_requested:
            self.get_logger().info(f"goal of step {goal.step} (cell {goal.cell}) {message}")
            goal_handle.canceled()
            return result
        self.get_logger().error(f"goal of step {goal.step} (cell {goal.cell}) failed: {message}")
        goal_handle.abort()
        return result

    async def _wait_for_pose(self, goal_handle) -> tuple[str, int] | None:
        """A goal that came while no pose comes waits for one (``on_control`` watches):
        None once it is back, else why the goal ends (``pose_wait`` passed, canceled) and
        the reason code."""
        if self.waiting is not None or self.route is not None:
            return "another goal is still running", GoToCell.Result.REJECTED
        self.waiting = (goal_handle, PoseWait(self.pose_timeout, self.pose_wait, self._now()),
                        Future())
        try:
            return await self.waiting[2]
        finally:
            self.waiting = None
            self._show_gap(None)

    def _pose_topic(self) -> str:
        return self.resolve_topic_name(SOURCES[self.source][0])

    def _show_gap(self, seconds: float | None) -> None:
        """WARN on /diagnostics while a goal waits for the pose (None: it does not)."""
        message = None if seconds is None else (
            f"no pose on '{self._pose_topic()}' for {seconds:.0f} s, waiting (up to "
            f"{self.pose_wait:g} s)")
        if message != self.gap_message:
            if message and not self.gap_message:
                self.get_logger().warning(f"no pose on '{self._pose_topic()}': robot stopped, "
                                          f"waiting up to {self.pose_wait:g} s for it")
            self.gap_message = message
            self._update_status()

    def _pose_gap(self, gap: PoseWait, now: float) -> tuple[str, float]:
        """``gap.update`` with the pose's time, shown on /diagnostics (WARN while waiting)."""
        state, seconds = gap.update(now, self.pose_time)
        self._show_gap(seconds if state == WAIT else None)
        if state == DRIVE and seconds > 0:
            self.get_logger().info(f"pose back after {seconds:.1f} s of waiting: driving on")
        return state, seconds

    def _lost(self, seconds: float) -> str:
        return (f"no pose on '{self._pose_topic()}' for {seconds:.1f} s (pose_wait "
                f"{self.pose_wait:g} s): stopped")

    def _watch_waiting(self, now: float) -> None:
        goal_handle, gap, back = self.waiting
        if back.done():
            return
        if goal_handle.is_cancel_requested:
            back.set_result(("canceled while waiting for a pose", GoToCell.Result.CANCELED))
            return
        state, seconds = self._pose_gap(gap, now)
        if state != WAIT:
            back.set_result(None if state == DRIVE else
                            (self._lost(seconds), GoToCell.Result.POSE_GAP))

    def on_shutdown(self) -> list:
        """Asked to stop (run_node): a zero Twist, so the base does not keep the last command;
        it is waited for (up to 0.5 s) because the process ends right after."""
        self.cmd_pub.publish(Twist())
        self.cmd_pub.wait_for_all_acked(Duration(seconds=0.5))
        return []

    def _send(self, command: Command) -> None:
        twist = Twist()
        twist.linear.x, twist.angular.z = command.linear, command.angular
        self.cmd_pub.publish(twist)

    def on_control(self) -> None:
        now = self._now()
        if self.waiting is not None:
            self._watch_waiting(now)
        if self.done is None or self.done.done():
            return
        if self.backoff is not None:
            command = None if self._pose_stale() else self.backoff.update(*self.pose[:2], now)
            self._send(command or Command())
            if command is None:
                self.done.set_result((False, f"{self.halt_message}; backed off "
                                             f"{self.backoff.travelled:.2f} m", self.halt_code))
                self.backoff = None
            return
        if self.goal_handle.is_cancel_requested:
            self._send(Command())
            self.done.set_result((False, "canceled: robot stopped", GoToCell.Result.CANCELED))
            return
        state, seconds = self._pose_gap(self.gap, now)
        if state != DRIVE:
            self._send(Command())       # no fresh pose: stand still while waiting for one
            if state == LOST:
                self.done.set_result((False, self._lost(seconds), GoToCell.Result.POSE_GAP))
            return
        self.route.pause(seconds)
        command, outcome = self.route.update(*self.pose, now)
        self._send(command)
        if outcome is Outcome.RUNNING:
            self.goal_handle.publish_feedback(
                GoToCell.Feedback(distance_remaining=self.route.distance))
        else:
            self.done.set_result((outcome is Outcome.ARRIVED, self.route.describe(now),
                                  ROUTE_REASONS[outcome]))


def _planar(pose) -> tuple[float, float, float]:
    """(x, y, yaw) of a geometry_msgs/Pose."""
    return pose.position.x, pose.position.y, yaw_of(pose.orientation.z, pose.orientation.w)


def main(args=None):
    return run_node(TurtlebotBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
