"""Belief node: the factor-graph belief (or the residual-GP baseline) over the light map.

Consumes ``light_configuration`` and ``measurement``, publishes after every event
``belief/snapshot`` (lightplace_msgs/BeliefSnapshot: what the planner scores hypothetical
measurements with: the covariance rows of the cells within its depth of the robot's cell, or
above ``core.mission.BLOCK_SNAPSHOT_ABOVE`` free cells only their block among those cells, the
only entries the search reads: ``covariance`` is then len(rows) x len(rows)) and
``belief`` (lightplace_msgs/BeliefState: mean/std of L, L^u, L^s and the log-likelihood of the
desired map, for the trigger and viewers), plus for viewers ``belief/mean_map``,
``belief/std_map`` and ``belief/error_map`` (|mean - desired|) as nav_msgs/OccupancyGrid on the
fixed scales of ``conversions.grid_to_msg`` (the same colour is the same value at every step),
``measured_cells`` (visualization_msgs/MarkerArray, after each measurement) and, once at start,
``obstacles`` (OccupancyGrid: 100 obstacle, 0 free), all latched.

A re-configuration (~10 ms at 13x13, a dense covariance inversion) is computed ahead from the
placer's announcement on ``light_configuration/requested``, while the sim or the operator
applies it; when that configuration arrives on ``light_configuration`` with no other event in
between, it is only swapped in (``HistoryBelief.prepare_configuration``); otherwise, or when
the announcement was missed, it is computed on arrival. The belief is the same either way.

The belief is a pure function of the ordered event history, and both input topics keep their
history (transient local), so a restarted belief node receives every event again and rebuilds
the same belief bit for bit. ``core.event_order.EventSequencer`` applies events in mission order
whatever order they arrive in.

Field runs: the robot starts where it stands, so the cell the first snapshot is centred on is
the one of the step-0 ``robot_pose``, and no event is applied before that pose is known.
Measurements after the mission's last step (``steps``) are the final survey's
(``field_survey_node``): they judge the final light and are not part of the belief.
"""
from __future__ import annotations

from nav_msgs.msg import OccupancyGrid
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from lightplace_msgs.msg import (BeliefSnapshot, BeliefState, CellPose, LightConfiguration,
                                 Measurement)

from lightplace_ros import conversions
from lightplace_ros.nodes.qos import ANNOUNCEMENT, BELIEF, HISTORY, LATCHED
from lightplace_ros.core.belief.event_order import EventSequencer
from lightplace_ros.core.belief.factor_graph import BeliefError, PreparedConfiguration
from lightplace_ros.core.mission import (configuration_dict, make_belief, planner_params,
                                         snapshot_of)
from lightplace_ros.nodes._spin import events_executor, run_node
from lightplace_ros.nodes.diagnostics import NodeDiagnostics
from lightplace_ros.nodes.mission_parameters import declare_mission_parameters
from lightplace_ros.nodes.trace import StepTrace



class BeliefNode(Node):
    def __init__(self, **node_options):
        super().__init__("lightplace_belief", **node_options)
        settings, scenario = declare_mission_parameters(self)
        self.world = scenario.world
        self.desired = scenario.desired
        self.belief = make_belief(settings.model, self.world)
        self.prediction = scenario.prediction_model()
        self.points = self.world.cell_centres[self.world.free_cells]
        self.sequencer = EventSequencer()
        self.ahead: tuple[tuple, PreparedConfiguration] | None = None   # (its key, the prepared)
        self.trace = StepTrace(self)
        self.step = 0
        self.config_id = -1
        self.steps = settings.steps
        self.robot_cell: int | None = None   # where the next plan starts: step 0's pose, then measured
        self.planner_depth = planner_params(settings).depth
        self.rejected = {"measurement": 0}
        self.diagnostics = NodeDiagnostics(
            self, lambda: {"step": self.step, "config_id": self.config_id}, self.rejected)
        self.snapshot_pub = self.create_publisher(BeliefSnapshot, "belief/snapshot", BELIEF)
        self.pub = self.create_publisher(BeliefState, "belief", BELIEF)
        self.mean_pub = self.create_publisher(OccupancyGrid, "belief/mean_map", LATCHED)
        self.std_pub = self.create_publisher(OccupancyGrid, "belief/std_map", LATCHED)
        self.error_pub = self.create_publisher(OccupancyGrid, "belief/error_map", LATCHED)
        self.measured_pub = self.create_publisher(MarkerArray, "measured_cells", LATCHED)
        self.measured: list[int] = []
        self._scale = conversions.light_scale(self.desired)
        self.create_publisher(OccupancyGrid, "obstacles", LATCHED).publish(
            conversions.obstacles_to_msg(self.world, self.get_clock().now().to_msg()))
        self.create_subscription(LightConfiguration, "light_configuration",
                                 self.on_configuration, HISTORY)
        self.create_subscription(Measurement, "measurement", self.on_measurement, HISTORY)
        self.create_subscription(CellPose, "robot_pose", self.on_pose, HISTORY)
        self.create_subscription(LightConfiguration, "light_configuration/requested",
                                 self.on_requested, ANNOUNCEMENT)
        self.get_logger().info(f"{settings.model} belief over {self.world.free_cells.size} free cells")

    def on_configuration(self, msg: LightConfiguration) -> None:
        self.trace("configuration received", msg.step)
        self.sequencer.add_configuration(msg.config_id, msg.step, msg)
        self._apply_ready_events()

    def on_requested(self, msg: LightConfiguration) -> None:
        """A configuration the placer has asked for: prepare it for the belief as it is now."""
        try:
            self.ahead = (_key(msg), self._prepare(msg))
        except (ValueError, BeliefError):
            self.ahead = None   # a request the sim refuses too; nothing to prepare
        self.trace("configuration prepared", msg.step)

    def _prepare(self, msg: LightConfiguration) -> PreparedConfiguration:
        configuration = conversions.configuration_from_msg(msg)
        return self.belief.prepare_configuration(
            msg.config_id, self.prediction.intensity(configuration, self.points))

    def _prepared(self, msg: LightConfiguration) -> PreparedConfiguration:
        """The applied configuration ``msg``, prepared: the one computed ahead if it is this
        configuration and no event came since, else computed now."""
        ahead, self.ahead = self.ahead, None
        if ahead is not None and ahead[0] == _key(msg) and self.belief.is_current(ahead[1]):
            return ahead[1]
        return self._prepare(msg)

    def on_pose(self, msg: CellPose) -> None:
        if msg.step == 0 and self.robot_cell is None:
            self.robot_cell = msg.cell
            self._apply_ready_events()

    def on_measurement(self, msg: Measurement) -> None:
        self.trace("measurement received", msg.step)
        if msg.step > self.steps:
            return   # the final survey's: it judges the final light, the belief stays as it is
        self.sequencer.add_measurement(msg.step, msg.config_id, msg)
        self._apply_ready_events()

    def _apply_ready_events(self) -> None:
        if self.robot_cell is None:
            return   # the first snapshot needs the robot's start cell (step 0's pose)
        for kind, msg in self.sequencer.ready():
            if kind == "configuration":
                self.belief.adopt_configuration(self._prepared(msg))
                self.config_id = msg.config_id
            else:
                try:
                    self.belief.add_measurement(msg.cell, msg.value)
                except ValueError as exc:
                    self.get_logger().error(f"measurement of step {msg.step} rejected: {exc}")
                    self.rejected["measurement"] += 1
                    continue
                self.step = msg.step
                self.robot_cell = msg.cell
                self.measured.append(msg.cell)
            self._publish(measured=kind != "configuration")

    def _publish(self, measured: bool = False) -> None:
        stamp = self.get_clock().now().to_msg()
        # first: the planner waits for it; the rest is for the trigger and viewers
        snapshot = snapshot_of(self.belief, self.robot_cell, self.planner_depth)
        self.snapshot_pub.publish(conversions.snapshot_to_msg(self.world, snapshot, self.step,
                                                              self.config_id, stamp))
        self.trace("snapshot published", self.step)
        log_likelihood = self.belief.log_likelihood(self.desired)
        mean, std = self.belief.mean(), self.belief.std()   # computed once for all three messages
        self.pub.publish(conversions.belief_to_msg(self.world, self.belief, self.step,
                                                   self.config_id, log_likelihood, stamp,
                                                   mean=mean, std=std))
        self.trace("belief published", self.step)
        self.mean_pub.publish(conversions.grid_to_msg(self.world, mean, self._scale, stamp))
        self.std_pub.publish(conversions.grid_to_msg(
            self.world, std, self._scale * conversions.STD_SCALE_FRACTION, stamp))
        self.error_pub.publish(conversions.grid_to_msg(
            self.world, abs(mean - self.desired), self._scale, stamp))
        if measured:
            self.measured_pub.publish(conversions.measured_cells_to_markers(
                self.world, self.measured, stamp))


def _key(msg: LightConfiguration) -> tuple:
    """What makes two configuration messages the same configuration event."""
    return msg.config_id, msg.step, configuration_dict(conversions.configuration_from_msg(msg))


def main(args=None):
    return run_node(BeliefNode, args, executor_factory=events_executor)


if __name__ == "__main__":
    raise SystemExit(main())
