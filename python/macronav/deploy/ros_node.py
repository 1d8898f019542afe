"""``macronav ros``: the planner as a ROS 2 node (needs the ``[ros]`` extra: rclpy and the message wheels).

    macronav ros --policy onnx:out/policy-small --params docs/macronav_ros.yaml

Subscribes to ``/map`` (``nav_msgs/OccupancyGrid``), ``/odom`` (``nav_msgs/Odometry``; or a
``geometry_msgs/PoseStamped`` topic when ``pose_topic`` is set) and ``/goal_pose`` (``PoseStamped``, as RViz sends
it). Plans at ``rate_hz`` (0: only when the robot reaches the last waypoint) and when the robot comes within
``reach_tolerance_m`` of the last waypoint; publishes ``/macronav/waypoint`` (``PoseStamped``), ``/macronav/path``
(``nav_msgs/Path``, the waypoints so far), ``/macronav/graph`` (``visualization_msgs/MarkerArray``: candidates,
edges, the chosen node) and ``/macronav/status`` (``std_msgs/String``: idle, planning, reached, failed).

A bad message (data length != width x height, resolution <= 0, a goal off the map or in a wall, a frame other than
``frame_id``, a pose older than ``pose_timeout_s``) is logged with the reason, gives no waypoint, and the node keeps
running. Every parameter is listed in :data:`PARAMETERS`.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from macronav.core import OCCUPIED_THRESHOLD

# name -> (default, meaning). Loaded from the --params YAML (ROS parameter-file layout or a flat mapping).
PARAMETERS: dict[str, tuple[Any, str]] = {
    "map_topic": ("/map", "nav_msgs/OccupancyGrid input"),
    "odom_topic": ("/odom", "nav_msgs/Odometry input (used when pose_topic is empty)"),
    "pose_topic": ("", "geometry_msgs/PoseStamped pose input instead of odometry"),
    "goal_topic": ("/goal_pose", "geometry_msgs/PoseStamped goal input (RViz 2D Goal Pose)"),
    "waypoint_topic": ("/macronav/waypoint", "PoseStamped output: the next waypoint"),
    "path_topic": ("/macronav/path", "nav_msgs/Path output: the waypoints of this goal so far"),
    "graph_topic": ("/macronav/graph", "MarkerArray output: candidates, kNN edges, chosen node"),
    "status_topic": ("/macronav/status", "std_msgs/String output: idle, planning, reached, failed"),
    "frame_id": ("map", "frame of the map; poses and goals in another frame are rejected"),
    "rate_hz": (1.0, "planning rate while a goal is active; 0 plans only when the last waypoint is reached"),
    "reach_tolerance_m": (0.3, "the robot has reached a waypoint within this distance"),
    "goal_tolerance_m": (0.3, "the robot has reached the goal within this distance"),
    "pose_timeout_s": (1.0, "poses older than this (header stamp) are rejected"),
    "max_decisions": (300, "status failed after this many decisions without reaching the goal"),
    "seed": (0, "seed of the planner's candidate draws"),
}
STATUSES = ("idle", "planning", "reached", "failed")


def _ros_available() -> bool:
    try:
        import rclpy  # noqa: F401, PLC0415
        from geometry_msgs.msg import PoseStamped  # noqa: F401, PLC0415
        from nav_msgs.msg import OccupancyGrid  # noqa: F401, PLC0415
        from visualization_msgs.msg import MarkerArray  # noqa: F401, PLC0415
    except ImportError:
        return False
    return True


def load_params(path: str | Path | None) -> dict[str, Any]:
    """Parameters from a YAML file: the ROS layout ``NODE: {ros__parameters: {...}}`` or a flat mapping. A file that
    is missing, not a regular file, over 1 MiB, not YAML or uses aliases, and unknown names, raise an error naming
    it (FileNotFoundError, else a ValueError)."""
    if path is None:
        return {}
    from macronav.maps.files import read_yaml_file  # noqa: PLC0415

    data = read_yaml_file(path, what="parameter file") or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of parameters")
    for value in data.values():
        if isinstance(value, dict) and "ros__parameters" in value:
            data = value["ros__parameters"] or {}
            break
    if not isinstance(data, dict):
        raise ValueError(f"{path}: ros__parameters must be a mapping of parameters")
    unknown = sorted(str(k) for k in set(data) - set(PARAMETERS))
    if unknown:
        raise ValueError(f"{path}: unknown parameters {unknown}; known: {sorted(PARAMETERS)}")
    for name, value in data.items():
        problem = _param_problem(name, value)
        if problem:
            raise ValueError(f"{path}: parameter {name} = {value!r}: {problem}")
    return {k: float(v) if isinstance(PARAMETERS[k][0], float) else v for k, v in data.items()}


# Parameters that must be > 0 (the rest of the numbers must be >= 0; max_decisions >= 1).
_POSITIVE = ("reach_tolerance_m", "goal_tolerance_m", "pose_timeout_s")


def _param_problem(name: str, value: Any) -> str:
    """Why ``value`` is not a valid ``name`` (its default's type, finite, in range), or ``""``."""
    default = PARAMETERS[name][0]
    if isinstance(default, str):
        if not isinstance(value, str):
            return "must be a string"
        return "must not be empty" if not value and name != "pose_topic" else ""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return "must be a number"
    if isinstance(default, int) and not isinstance(value, int):
        return "must be an integer"
    if not math.isfinite(value):
        return "must be finite"
    if name == "max_decisions" and value < 1:
        return "must be >= 1"
    if name in _POSITIVE and value <= 0:
        return "must be > 0"
    return "must be >= 0" if value < 0 else ""


def make_planner(spec: str, seed: int = 0):
    """``onnx:DIR`` (onnxruntime), ``checkpoint:PATH`` (torch) or a baseline name (``optimistic``)."""
    from macronav.deploy.planner import Planner  # noqa: PLC0415

    return Planner(spec, seed=seed)


def build_node(planner: Any, params: dict[str, Any] | None = None, name: str = "macronav"):
    """The planner node (rclpy must be initialised). ``params`` override :data:`PARAMETERS`' defaults."""
    from rclpy.node import Node  # noqa: PLC0415
    from rclpy.parameter import Parameter  # noqa: PLC0415

    from geometry_msgs.msg import Point, PoseStamped  # noqa: PLC0415
    from nav_msgs.msg import OccupancyGrid, Odometry, Path as PathMsg  # noqa: PLC0415
    from std_msgs.msg import ColorRGBA, String  # noqa: PLC0415
    from visualization_msgs.msg import Marker, MarkerArray  # noqa: PLC0415

    overrides = [Parameter(k, value=v) for k, v in (params or {}).items()]

    class MacroNavNode(Node):
        def __init__(self) -> None:
            super().__init__(name, parameter_overrides=overrides)
            for key, (default, _) in PARAMETERS.items():
                self.declare_parameter(key, default)
            p = {k: self.get_parameter(k).value for k in PARAMETERS}
            self.p = p
            self.planner = planner
            self.frame = str(p["frame_id"])
            self.warnings: list[str] = []  # every rejected message's reason (also logged)
            self.decision_times: list[float] = []
            self.status = ""
            self.grid = None
            self.resolution = 0.0
            self.origin = np.zeros(2)
            self.pose: np.ndarray | None = None
            self.pose_time = 0.0
            self.goal: np.ndarray | None = None
            self.waypoint: np.ndarray | None = None
            self.waypoints: list[np.ndarray] = []
            self.trail: list[np.ndarray] = []
            self.decisions = 0
            self.pub_waypoint = self.create_publisher(PoseStamped, p["waypoint_topic"], 10)
            self.pub_path = self.create_publisher(PathMsg, p["path_topic"], 10)
            self.pub_graph = self.create_publisher(MarkerArray, p["graph_topic"], 10)
            self.pub_status = self.create_publisher(String, p["status_topic"], 10)
            self.create_subscription(OccupancyGrid, p["map_topic"], self.on_map, 10)
            if p["pose_topic"]:
                self.create_subscription(PoseStamped, p["pose_topic"], self.on_pose_stamped, 10)
            else:
                self.create_subscription(Odometry, p["odom_topic"], self.on_odom, 10)
            self.create_subscription(PoseStamped, p["goal_topic"], self.on_goal, 10)
            if float(p["rate_hz"]) > 0:
                self.create_timer(1.0 / float(p["rate_hz"]), self.on_timer)
            self.set_status("idle")

        # ---------------------------------------------------------------- helpers
        def warn(self, reason: str) -> None:
            self.warnings.append(reason)
            self.get_logger().warning(reason)

        def set_status(self, status: str) -> None:
            self.status = status
            self.pub_status.publish(String(data=status))

        def _frame_ok(self, header, what: str) -> bool:
            if header.frame_id != self.frame:
                self.warn(f"{what} rejected: frame '{header.frame_id}' differs from the map frame '{self.frame}'")
                return False
            return True

        def _age(self, header) -> float:
            stamp = header.stamp.sec + 1e-9 * header.stamp.nanosec
            return self.get_clock().now().nanoseconds * 1e-9 - stamp

        def _stamp(self, msg) -> None:
            msg.header.frame_id = self.frame
            msg.header.stamp = self.get_clock().now().to_msg()

        # ---------------------------------------------------------------- inputs
        def on_map(self, msg) -> None:
            info = msg.info
            if not self._frame_ok(msg.header, "map"):
                return
            n = int(info.width) * int(info.height)
            if len(msg.data) != n or n == 0:
                self.warn(f"map rejected: data length {len(msg.data)} does not match width x height = "
                          f"{info.width} x {info.height} = {n}")
                return
            if not (info.resolution > 0 and math.isfinite(info.resolution)):
                self.warn(f"map rejected: resolution {info.resolution} must be > 0")
                return
            q = info.origin.orientation
            if abs(q.x) + abs(q.y) + abs(q.z) > 1e-6:
                self.warn("map rejected: a rotated map origin is not supported (orientation must be identity)")
                return
            self.grid = np.asarray(msg.data, dtype=np.int8).reshape(int(info.height), int(info.width))
            self.resolution = float(info.resolution)
            self.origin = np.array([info.origin.position.x, info.origin.position.y], dtype=np.float64)

        def on_odom(self, msg) -> None:
            self._pose(msg.header, msg.pose.pose.position, "odometry")

        def on_pose_stamped(self, msg) -> None:
            self._pose(msg.header, msg.pose.position, "pose")

        def _pose(self, header, position, what: str) -> None:
            if not self._frame_ok(header, what):
                return
            age = self._age(header)
            timeout = float(self.p["pose_timeout_s"])
            if age > timeout:
                self.warn(f"{what} rejected: it is {age:.2f} s old (pose_timeout_s = {timeout})")
                return
            xy = np.array([position.x, position.y], dtype=np.float64)
            if not np.isfinite(xy).all():
                self.warn(f"{what} rejected: non-finite position {tuple(xy.tolist())}")
                return
            self.pose, self.pose_time = xy, time.monotonic()
            if not self.trail or np.hypot(*(xy - self.trail[-1])) > 0.05:
                self.trail.append(xy)
            if self.goal is not None and self.waypoint is not None:
                if np.hypot(*(xy - self.waypoint)) <= float(self.p["reach_tolerance_m"]):
                    self.waypoint = None
                    self.plan_once("waypoint reached")

        def on_goal(self, msg) -> None:
            if not self._frame_ok(msg.header, "goal"):
                return
            goal = np.array([msg.pose.position.x, msg.pose.position.y], dtype=np.float64)
            if not np.isfinite(goal).all():
                self.warn(f"goal rejected: non-finite position {tuple(goal.tolist())}")
                return
            if self.grid is None:
                self.warn("goal rejected: no map received yet")
                return
            h, w = self.grid.shape
            cell = (goal - self.origin) / self.resolution
            if not (0 <= cell[0] < w and 0 <= cell[1] < h):
                self.warn(f"goal rejected: ({goal[0]:.2f}, {goal[1]:.2f}) m is outside the map")
                return
            value = int(self.grid[int(cell[1]), int(cell[0])])
            if value >= OCCUPIED_THRESHOLD:
                self.warn(f"goal rejected: ({goal[0]:.2f}, {goal[1]:.2f}) m is in a wall (occupancy {value})")
                return
            self.goal = goal
            self.planner.reset()
            self.waypoint, self.waypoints, self.decisions = None, [], 0
            self.trail = [self.pose] if self.pose is not None else []
            self.get_logger().info(f"new goal ({goal[0]:.2f}, {goal[1]:.2f})")
            self.set_status("planning")
            self.plan_once("new goal")

        def on_timer(self) -> None:
            if self.goal is not None:
                self.plan_once("rate")

        # ---------------------------------------------------------------- planning
        def plan_once(self, reason: str) -> None:
            if self.goal is None or self.grid is None or self.pose is None:
                return
            if time.monotonic() - self.pose_time > float(self.p["pose_timeout_s"]) + 1.0 / max(
                    float(self.p["rate_hz"]), 1e-3):
                self.warn("no plan: the last pose is older than pose_timeout_s")
                return
            if np.hypot(*(self.pose - self.goal)) <= float(self.p["goal_tolerance_m"]):
                self.get_logger().info("goal reached")
                self.goal = None
                self.set_status("reached")
                return
            if self.decisions >= int(self.p["max_decisions"]):
                self.warn(f"failed: {self.decisions} decisions without reaching the goal")
                self.goal = None
                self.set_status("failed")
                return
            path = np.array(self.trail[:-1]) if len(self.trail) > 1 else None
            try:
                waypoint, info = self.planner.plan(self.grid, self.resolution, self.origin, self.pose, self.goal,
                                                   path=path)
            except ValueError as exc:
                self.warn(f"no plan: {exc}")
                return
            self.trail = [self.pose]
            self.decisions += 1
            self.decision_times.append(info["timings"]["total"])
            self.waypoint = waypoint
            self.waypoints.append(waypoint)
            self.publish(waypoint, info)
            self.set_status("planning")

        def publish(self, waypoint: np.ndarray, info: dict) -> None:
            msg = PoseStamped()
            self._stamp(msg)
            msg.pose.position.x, msg.pose.position.y = float(waypoint[0]), float(waypoint[1])
            heading = math.atan2(waypoint[1] - self.pose[1], waypoint[0] - self.pose[0])
            msg.pose.orientation.z, msg.pose.orientation.w = math.sin(heading / 2), math.cos(heading / 2)
            self.pub_waypoint.publish(msg)
            path = PathMsg()
            self._stamp(path)
            for wp in self.waypoints:
                pose = PoseStamped()
                pose.header = path.header
                pose.pose.position.x, pose.pose.position.y = float(wp[0]), float(wp[1])
                pose.pose.orientation.w = 1.0
                path.poses.append(pose)
            self.pub_path.publish(path)
            self.pub_graph.publish(self.markers(info))

        def markers(self, info: dict):
            nodes = info["nodes"]
            scale = max(self.resolution * 2, 0.1)
            array = MarkerArray()
            clear = Marker()
            clear.action = Marker.DELETEALL
            array.markers.append(clear)

            def marker(mid: int, kind: int, rgba: tuple, size: float):
                m = Marker()
                self._stamp(m)
                m.ns, m.id, m.type, m.action = "macronav", mid, kind, Marker.ADD
                m.pose.orientation.w = 1.0
                m.scale.x = m.scale.y = m.scale.z = size
                m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
                return m

            cand = marker(0, Marker.SPHERE_LIST, (0.2, 0.6, 1.0, 0.9), scale)
            cand.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in info["candidates"]]
            edges = marker(1, Marker.LINE_LIST, (0.6, 0.6, 0.6, 0.6), scale / 4)
            for i, j in info["edges"]:
                for k in (i, j):
                    edges.points.append(Point(x=float(nodes[k, 0]), y=float(nodes[k, 1]), z=0.0))
            chosen = marker(2, Marker.SPHERE, (1.0, 0.3, 0.1, 1.0), scale * 1.8)
            chosen.pose.position.x, chosen.pose.position.y = (float(v) for v in nodes[info["action"]])
            array.markers += [cand, edges, chosen]
            return array

    return MacroNavNode()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", required=True, help="onnx:DIR (exported), checkpoint:PATH (torch) or optimistic")
    parser.add_argument("--params", type=Path, default=None, help="YAML of node parameters (see docs/deploy.md)")
    parser.add_argument("--name", default="macronav", help="ROS node name")
    parser.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: run until "
                        "interrupted)")


def run(args: argparse.Namespace) -> int:
    if not _ros_available():
        raise ImportError("macronav ros needs ROS 2 (rclpy and the message packages): pip install 'macronav[ros]'")
    import rclpy  # noqa: PLC0415

    params = load_params(args.params)
    planner = make_planner(args.policy, seed=int(params.get("seed", 0)))
    rclpy.init()
    node = build_node(planner, params, name=args.name)
    node.get_logger().info(f"macronav planner {args.policy} ready; waiting for map, pose and goal")
    end = time.monotonic() + args.duration if args.duration > 0 else math.inf
    try:
        while rclpy.ok() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
