"""The one place where ROS messages become core types and back.

Nodes call these functions and nothing else touches message fields, so a change of an
interface in ``msg_defs/`` is a change here. Arrays are float64 end to end: a value crosses
the graph bit for bit, which the lockstep equality with the in-process mission relies on.
"""
from __future__ import annotations

import array
import base64

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseStamped
from lightplace_msgs.msg import BeliefSnapshot as BeliefSnapshotMsg, BeliefState, CellPose
from lightplace_msgs.msg import LightConfiguration as LightConfigurationMsg
from lightplace_msgs.msg import Measurement, Plan, StepReport
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import OccupancyGrid, Path
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from lightplace_ros.core.light.lighting import LightConfiguration
from lightplace_ros.core.decision.planner_base import BeliefSnapshot
from lightplace_ros.core.decision.trigger_statistic import BeliefMaps
from lightplace_ros.core.light.world import World

#: the frame every lightplace message is expressed in: the grid's (world (0, 0) is the corner
#: of cell 0, x along the rows). The field bridge publishes its static transform into the
#: pose's frame (``odom`` or ``map``) on ``/tf_static``, so RViz puts the maps under the robot
FRAME_ID = "grid"


def header(stamp=None) -> Header:
    """A header in FRAME_ID. Nodes always pass the stamp (the functions only nodes call
    require it); ``None`` (stamp 0) is for tests building inputs."""
    h = Header(frame_id=FRAME_ID)
    if stamp is not None:
        h.stamp = stamp
    return h


# --- light configurations ------------------------------------------------------------------
def configuration_to_msg(configuration: LightConfiguration, config_id: int, step: int,
                         stamp=None) -> LightConfigurationMsg:
    return LightConfigurationMsg(
        header=header(stamp), config_id=int(config_id), step=int(step),
        positions=[Point(x=float(x), y=float(y), z=0.0) for x, y in configuration.positions],
        brightness=[float(b) for b in configuration.brightness])


def configuration_from_msg(msg: LightConfigurationMsg) -> LightConfiguration:
    positions = np.array([[p.x, p.y] for p in msg.positions], dtype=float).reshape(-1, 2)
    return LightConfiguration(positions=positions, brightness=np.array(msg.brightness, dtype=float))


# --- robot pose ------------------------------------------------------------------------------
def cell_pose_to_msg(world: World, cell: int, step: int, stamp=None) -> CellPose:
    x, y = world.cell_centres[cell]
    pose = Pose()
    pose.position.x, pose.position.y = float(x), float(y)
    pose.orientation.w = 1.0
    return CellPose(header=header(stamp), step=int(step), cell=int(cell), pose=pose)


def path_to_msg(world: World, cells, stamp) -> Path:
    """A nav_msgs/Path through the centres of ``cells`` (for RViz / Foxglove)."""
    return extend_path(world, Path(header=header(stamp)), cells, stamp)


def extend_path(world: World, msg: Path, cells, stamp) -> Path:
    """``msg`` with the centres of ``cells`` appended, stamped ``stamp`` (the path's header too):
    a growing route costs one pose per step instead of a rebuild of every pose."""
    msg.header.stamp = stamp
    for cell in cells:
        pose = PoseStamped(header=header(stamp))
        pose.pose.position.x, pose.pose.position.y = map(float, world.cell_centres[cell])
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


# --- measurements ----------------------------------------------------------------------------
def measurement_to_msg(step: int, config_id: int, cell: int, value: float, variance: float,
                       stamp) -> Measurement:
    return Measurement(header=header(stamp), step=int(step), config_id=int(config_id),
                       cell=int(cell), value=float(value), variance=float(variance))


# --- beliefs ---------------------------------------------------------------------------------
def float64_field(values) -> array.array:
    """A float64[] field value in one memory copy (the generated setter would otherwise copy
    element by element; for the covariance rows that is rows x n_free Python floats)."""
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def _free_cells_field(world: World) -> array.array:
    return array.array("i", np.asarray(world.free_cells, dtype=np.int32).tobytes())


def _float64_array(values) -> np.ndarray:
    return np.frombuffer(values, dtype=np.float64).copy()


def belief_to_msg(world: World, belief, step: int, config_id: int, log_likelihood: float,
                  stamp, mean: np.ndarray | None = None,
                  std: np.ndarray | None = None) -> BeliefState:
    """``mean`` / ``std`` of L may be passed when the caller has them already."""
    return BeliefState(
        header=header(stamp), step=int(step), config_id=int(config_id),
        free_cells=_free_cells_field(world),
        mean=float64_field(belief.mean() if mean is None else mean),
        std=float64_field(belief.std() if std is None else std),
        mean_unknown=float64_field(belief.mean_unknown()),
        std_unknown=float64_field(belief.std_unknown()),
        mean_configured=float64_field(belief.mean_configured()),
        std_configured=float64_field(belief.std_configured()),
        measurement_variance=float(belief.measurement_variance),
        log_likelihood_desired=float(log_likelihood))


def belief_maps_from_msg(msg: BeliefState) -> BeliefMaps:
    """The per-cell maps a trigger statistic needs, as the belief node computed them."""
    return BeliefMaps(mean=_float64_array(msg.mean), std=_float64_array(msg.std),
                      std_unknown=_float64_array(msg.std_unknown),
                      std_configured=_float64_array(msg.std_configured))


def snapshot_to_msg(world: World, snapshot: BeliefSnapshot, step: int, config_id: int,
                    stamp) -> BeliefSnapshotMsg:
    return BeliefSnapshotMsg(
        header=header(stamp), step=int(step), config_id=int(config_id),
        free_cells=_free_cells_field(world), mean=float64_field(snapshot.mean),
        variance=float64_field(snapshot.variance),
        rows=array.array("i", np.asarray(snapshot.rows, dtype=np.int32).tobytes()),
        covariance=float64_field(snapshot.covariance.ravel()),
        measurement_variance=snapshot.measurement_variance)


def snapshot_from_msg(msg: BeliefSnapshotMsg) -> BeliefSnapshot:
    rows = np.asarray(msg.rows, dtype=int)
    return BeliefSnapshot(mean=_float64_array(msg.mean),
                          covariance=_float64_array(msg.covariance).reshape(rows.size, -1),
                          measurement_variance=float(msg.measurement_variance), rows=rows,
                          variance=_float64_array(msg.variance))


def check_belief_grid(world: World, msg: BeliefState) -> None:
    """Raise ValueError when a belief (BeliefState or BeliefSnapshot) was computed on another
    grid than this node's world."""
    if not np.array_equal(np.asarray(msg.free_cells), world.free_cells):
        raise ValueError(f"belief has {len(msg.free_cells)} free cells, this node's world has "
                         f"{world.free_cells.size}: the nodes were started with different worlds")


# --- plans and step reports ------------------------------------------------------------------
def plan_to_msg(step: int, cells, stamp) -> Plan:
    return Plan(header=header(stamp), step=int(step), cells=[int(c) for c in cells])


def step_report_to_msg(step: int, config_id: int, reconfigured: bool, log_likelihood: float,
                       objective: float, evaluations: int, reconfigurations_left: int | None,
                       stamp) -> StepReport:
    """``reconfigurations_left``: None when the budget is unlimited (-1 in the message)."""
    return StepReport(header=header(stamp), step=int(step), config_id=int(config_id),
                      reconfigured=bool(reconfigured), log_likelihood=float(log_likelihood),
                      placement_objective=float(objective), placement_evaluations=int(evaluations),
                      reconfigurations_left=-1 if reconfigurations_left is None
                      else int(reconfigurations_left))


# --- visualisation ---------------------------------------------------------------------------
#: the maps' codes in an OccupancyGrid (``grid_to_msg``): light 0..LIGHT_MAX, linear on a fixed
#: scale, values above it saturate at LIGHT_MAX; OBSTACLE for an obstacle cell (never a light
#: value); UNKNOWN (-1) for a free cell without a value. With RViz's "costmap" colour scheme
#: light runs blue to red and obstacles stand out in their own colour.
LIGHT_MAX = 98
OBSTACLE = 100
UNKNOWN = -1
#: the std maps' scale, as a fraction of the light maps' scale (``light_scale``): fixed, so a
#: colour means the same std at every step of every run of a level
STD_SCALE_FRACTION = 0.5


def light_scale(desired: np.ndarray) -> float:
    """The fixed light scale of the desired, true, mean and error maps: 1.5 x the desired map's
    maximum is LIGHT_MAX; the std maps use STD_SCALE_FRACTION of it."""
    return float(np.max(desired)) * 1.5


def _grid_msg(world: World, data: np.ndarray, stamp) -> OccupancyGrid:
    msg = OccupancyGrid(header=header(stamp))
    msg.info.resolution = float(world.spacing)
    msg.info.width, msg.info.height = world.nx, world.ny
    msg.info.origin.position.x, msg.info.origin.position.y = world.origin
    msg.info.origin.orientation.w = 1.0
    msg.data = array.array("b", data.astype(np.int8).tobytes())
    return msg


def grid_to_msg(world: World, values: np.ndarray, scale_max: float, stamp) -> OccupancyGrid:
    """A free-cell map as an OccupancyGrid: 0..LIGHT_MAX = 0..scale_max (above: LIGHT_MAX),
    obstacles OBSTACLE, a non-finite value UNKNOWN. Pass a fixed ``scale_max``
    (``light_scale``), never the map's own maximum, so that colours compare across steps."""
    data = np.full(world.n_cells, OBSTACLE, dtype=np.int8)
    scaled = np.clip(np.asarray(values) / max(scale_max, 1e-12) * LIGHT_MAX, 0, LIGHT_MAX)
    data[world.free_cells] = np.where(np.isfinite(scaled), np.round(scaled), UNKNOWN)
    return _grid_msg(world, data, stamp)


def obstacles_to_msg(world: World, stamp) -> OccupancyGrid:
    """The obstacles as a layer of their own: OBSTACLE in obstacle cells, 0 in free ones."""
    data = np.where(world.free_mask, 0, OBSTACLE).astype(np.int8)
    return _grid_msg(world, data, stamp)


def measured_cells_to_markers(world: World, cells, stamp) -> MarkerArray:
    """The measured cells as one marker (a small cube at each cell's centre, once per cell)."""
    m = Marker(header=header(stamp), ns="measured_cells", id=0, type=Marker.CUBE_LIST,
               action=Marker.ADD)
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = world.spacing * 0.3
    m.scale.z = 0.02
    m.color = ColorRGBA(r=0.1, g=0.4, b=1.0, a=0.9)
    m.points = [Point(x=float(x), y=float(y), z=0.01)
                for x, y in world.cell_centres[sorted(set(int(c) for c in cells))]]
    return MarkerArray(markers=[m])


def pose_stamped_to_msg(x: float, y: float, yaw: float, stamp) -> PoseStamped:
    """The robot's live pose in the grid frame (x, y in metres, yaw in radians)."""
    msg = PoseStamped(header=header(stamp))
    msg.pose.position.x, msg.pose.position.y = float(x), float(y)
    msg.pose.orientation.z, msg.pose.orientation.w = float(np.sin(yaw / 2)), float(np.cos(yaw / 2))
    return msg


def lights_to_markers(configuration: LightConfiguration, stamp) -> MarkerArray:
    """One sphere per light, its shade the brightness (for RViz / Foxglove)."""
    markers = MarkerArray()
    markers.markers.append(Marker(header=header(stamp), ns="lights", action=Marker.DELETEALL))
    for i, ((x, y), b) in enumerate(zip(configuration.positions, configuration.brightness)):
        m = Marker(header=header(stamp), ns="lights", id=i, type=Marker.SPHERE, action=Marker.ADD)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = float(x), float(y), 0.1
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 0.12
        m.color = ColorRGBA(r=1.0, g=0.85, b=0.1, a=float(0.2 + 0.8 * b))
        markers.markers.append(m)
    return markers


# --- diagnostics -----------------------------------------------------------------------------
def status_to_msg(name: str, level: bytes, message: str, values: dict,
                  hardware_id: str = "") -> DiagnosticStatus:
    """One DiagnosticStatus; ``values`` become its key/value pairs (values as text)."""
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()])


def diagnostics_to_msg(statuses, stamp) -> DiagnosticArray:
    return DiagnosticArray(header=header(stamp), status=list(statuses))


# --- checkpoints -----------------------------------------------------------------------------
def message_to_text(msg) -> str:
    """Any message as text (its CDR bytes in base64): a node's checkpoint keeps what it
    published, to publish it again, unchanged, after a restart."""
    return base64.b64encode(serialize_message(msg)).decode("ascii")


def message_from_text(text: str, message_type):
    """The message ``message_to_text`` wrote."""
    return deserialize_message(base64.b64decode(text), message_type)
