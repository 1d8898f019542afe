"""The ROS 2 planner node over loopback: a simulated robot reaches the goal, bad messages are survived with a
logged reason. Skipped when the ``[ros]`` extra (rclpy and the message wheels) is not installed."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="needs the [ros] extra (pip install 'macronav[ros]')")
pytest.importorskip("nav_msgs.msg", reason="needs the [ros] extra")
pytest.importorskip("visualization_msgs.msg", reason="needs the [ros] extra")
pytest.importorskip("onnxruntime")

from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry, Path as PathMsg  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from macronav.deploy.planner import Planner  # noqa: E402
from macronav.deploy.ros_node import build_node, load_params  # noqa: E402
from macronav.deploy.sim import SimRobot  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CHECKPOINT = ROOT / "checkpoints" / "small-ssl.pt"
EPISODES = ROOT / "benchmarks" / "episodes" / "procedural_test.json"
# Easy / medium procedural test episodes that `macronav eval --policy onnx:DIR` (small-ssl) succeeds on.
EPISODE_INDICES = (0, 1, 3, 18, 27)
ORIGIN = (-12.5, 4.0)  # a map frame whose origin is not cell (0, 0)'s corner at 0


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    pytest.importorskip("torch")
    if not CHECKPOINT.is_file():
        pytest.skip("checkpoints/small-ssl.pt is not in this tree")
    from macronav.deploy.export import export_checkpoint

    out = tmp_path_factory.mktemp("onnx-ros")
    export_checkpoint(CHECKPOINT, out)
    return out


@pytest.fixture()
def ros():
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))  # keep off other runs' traffic
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init()
    yield
    rclpy.shutdown()


def grid_msg(node: Node, grid: np.ndarray, resolution: float, origin, frame: str = "map") -> OccupancyGrid:
    msg = OccupancyGrid()
    msg.header.frame_id = frame
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.info.resolution = float(resolution)
    msg.info.height, msg.info.width = (int(v) for v in grid.shape)
    msg.info.origin.position.x, msg.info.origin.position.y = float(origin[0]), float(origin[1])
    msg.info.origin.orientation.w = 1.0
    msg.data = grid.reshape(-1).tolist()
    return msg


def pose_msg(node: Node, xy, frame: str = "map", age_s: float = 0.0) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame
    stamp = node.get_clock().now().nanoseconds - int(age_s * 1e9)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 10**9)
    msg.pose.position.x, msg.pose.position.y = float(xy[0]), float(xy[1])
    msg.pose.orientation.w = 1.0
    return msg


class RobotNode(Node):
    """Plays the robot: publishes the belief map and odometry, drives to every waypoint it receives."""

    def __init__(self, robot: SimRobot) -> None:
        super().__init__("sim_robot")
        self.robot = robot
        self.pub_map = self.create_publisher(OccupancyGrid, "/map", 10)
        self.pub_odom = self.create_publisher(Odometry, "/odom", 10)
        self.pub_goal = self.create_publisher(PoseStamped, "/goal_pose", 10)
        self.create_subscription(PoseStamped, "/macronav/waypoint", self.on_waypoint, 10)
        self.create_subscription(String, "/macronav/status", lambda m: self.statuses.append(m.data), 10)
        self.create_subscription(PathMsg, "/macronav/path", lambda m: self.paths.append(len(m.poses)), 10)
        self.create_subscription(MarkerArray, "/macronav/graph", lambda m: self.graphs.append(len(m.markers)), 10)
        self.statuses: list[str] = []
        self.paths: list[int] = []
        self.graphs: list[int] = []
        self.waypoints = 0
        self.map_dirty = True
        self.create_timer(0.02, self.tick)

    def publish_map(self) -> None:
        self.pub_map.publish(grid_msg(self, self.robot.belief, self.robot.resolution, self.robot.origin))

    def tick(self) -> None:
        if self.map_dirty:
            self.publish_map()
            self.map_dirty = False
            return  # odometry on the next tick, after the new map
        odom = Odometry()
        odom.header = pose_msg(self, self.robot.xy).header
        odom.pose.pose.position.x, odom.pose.pose.position.y = (float(v) for v in self.robot.xy)
        odom.pose.pose.orientation.w = 1.0
        self.pub_odom.publish(odom)

    def send_goal(self) -> None:
        self.pub_goal.publish(pose_msg(self, self.robot.goal_xy))

    def on_waypoint(self, msg: PoseStamped) -> None:
        self.waypoints += 1
        self.robot.drive_to((msg.pose.position.x, msg.pose.position.y))
        self.map_dirty = True


def spin_until(executor, condition, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
        if condition():
            return True
    return False


class Peer:
    """A node beside the planner node: publishes the map, the pose (``Odometry`` on /odom, or ``PoseStamped`` on
    ``pose_topic``) and the goal, records the waypoints, and spins both nodes on one executor."""

    def __init__(self, node, name: str, pose_topic: str | None = None):
        self.node, self.peer = node, Node(name)
        self.pub_map = self.peer.create_publisher(OccupancyGrid, "/map", 10)
        self.pub_pose = (self.peer.create_publisher(Odometry, "/odom", 10) if pose_topic is None else
                         self.peer.create_publisher(PoseStamped, pose_topic, 10))
        self.pub_goal = self.peer.create_publisher(PoseStamped, "/goal_pose", 10)
        self.waypoints = []
        self.peer.create_subscription(PoseStamped, "/macronav/waypoint", self.waypoints.append, 10)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(node)
        self.executor.add_node(self.peer)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.peer.destroy_node()


def test_eval_succeeds_on_the_ros_episodes(exported):
    from macronav.envs import NavConfig
    from macronav.evaluation.runner import EvalOptions, evaluate

    nav = NavConfig(map_source="episodes", episodes=str(EPISODES))
    results = evaluate(EvalOptions(policy=f"onnx:{exported}", nav_config=nav, episode_indices=list(EPISODE_INDICES),
                                   workers=1, progress=False))
    assert all(r.success for r in results)


def test_node_brings_the_simulated_robot_to_the_goal(ros, exported):
    params = {"rate_hz": 0.0, "goal_tolerance_m": 0.25, "reach_tolerance_m": 0.05, "max_decisions": 128,
              "pose_timeout_s": 5.0}
    reached = []
    for index in EPISODE_INDICES:
        robot = SimRobot.from_episode(str(EPISODES), index, origin=ORIGIN)
        node = build_node(Planner(exported, seed=index), params)
        sim = RobotNode(robot)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.add_node(sim)
        try:
            assert spin_until(executor, lambda: node.grid is not None and node.pose is not None, 10.0)
            sim.send_goal()
            done = spin_until(executor, lambda: sim.statuses[-1:] in (["reached"], ["failed"]), 90.0)
            assert done, f"episode {index}: no final status (statuses {sim.statuses[-3:]})"
            assert not node.warnings, node.warnings
            reached.append(sim.statuses[-1] == "reached" and robot.at_goal(0.25))
            assert sim.waypoints == node.decisions and sim.paths[-1] == node.decisions
            assert sim.graphs and min(sim.graphs) == 4  # delete-all, candidates, edges, chosen node
        finally:
            executor.shutdown()
            node.destroy_node()
            sim.destroy_node()
    assert all(reached), dict(zip(EPISODE_INDICES, reached))


def test_node_survives_bad_messages_and_says_why(ros, exported):
    node = build_node(Planner(exported), {"rate_hz": 0.0, "pose_timeout_s": 1.0})
    side = Peer(node, "bad_peer")
    peer, pub_map, pub_odom, pub_goal, waypoints = side.peer, side.pub_map, side.pub_pose, side.pub_goal, side.waypoints
    executor = side.executor
    grid = np.full((60, 80), -1, np.int8)
    grid[10:50, 10:70] = 0
    grid[30, 40] = 100
    res, origin = 0.2, (1.0, -2.0)

    def odom(xy, frame="map", age_s=0.0):
        msg = Odometry()
        msg.header = pose_msg(peer, xy, frame, age_s).header
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(xy[0]), float(xy[1])
        msg.pose.pose.orientation.w = 1.0
        return msg

    def send(pub, msg, expect: str) -> None:
        before = len(node.warnings)
        pub.publish(msg)
        assert spin_until(executor, lambda: len(node.warnings) > before, 5.0), f"no warning for {expect}"
        assert expect in node.warnings[-1], node.warnings[-1]

    try:
        assert spin_until(executor, lambda: peer.count_subscribers("/map") > 0, 5.0)
        bad = grid_msg(peer, grid, res, origin)
        bad.data = bad.data[:-3]
        send(pub_map, bad, "does not match width x height")
        send(pub_map, grid_msg(peer, grid, 0.0, origin), "resolution")
        send(pub_map, grid_msg(peer, grid, -0.5, origin), "resolution")
        send(pub_map, grid_msg(peer, grid, res, origin, frame="odom"), "differs from the map frame")
        assert node.grid is None  # nothing bad was accepted
        pub_map.publish(grid_msg(peer, grid, res, origin))
        assert spin_until(executor, lambda: node.grid is not None, 5.0)
        robot = (origin[0] + 20.5 * res, origin[1] + 20.5 * res)
        send(pub_odom, odom(robot, age_s=5.0), "old")
        send(pub_odom, odom(robot, frame="base_link"), "differs from the map frame")
        pub_odom.publish(odom(robot))
        assert spin_until(executor, lambda: node.pose is not None, 5.0)
        send(pub_goal, pose_msg(peer, (100.0, 0.0)), "outside the map")
        send(pub_goal, pose_msg(peer, (origin[0] + 40.5 * res, origin[1] + 30.5 * res)), "in a wall")
        send(pub_goal, pose_msg(peer, (origin[0] + 30.5 * res, origin[1] + 20.5 * res), frame="odom"),
             "differs from the map frame")
        assert not waypoints and node.goal is None
        # still alive: a good goal gets a waypoint
        pub_goal.publish(pose_msg(peer, (origin[0] + 30.5 * res, origin[1] + 20.5 * res)))
        assert spin_until(executor, lambda: len(waypoints) > 0, 5.0)
        assert node.status == "planning"
    finally:
        side.close()


def test_params_file_layouts(tmp_path):
    ros_layout = tmp_path / "ros.yaml"
    ros_layout.write_text("macronav:\n  ros__parameters:\n    rate_hz: 2.0\n    frame_id: world\n")
    assert load_params(ros_layout) == {"rate_hz": 2.0, "frame_id": "world"}
    flat = tmp_path / "flat.yaml"
    flat.write_text("map_topic: /grid\n")
    assert load_params(flat) == {"map_topic": "/grid"}
    bad = tmp_path / "bad.yaml"
    bad.write_text("rate: 2\n")
    with pytest.raises(ValueError, match="unknown parameters"):
        load_params(bad)


def test_ros_cli_runs_the_node(tmp_path):
    """``macronav ros`` starts a node from a parameter file and stops after --duration."""
    import subprocess
    import sys

    params = tmp_path / "params.yaml"
    params.write_text("macronav:\n  ros__parameters:\n    rate_hz: 2.0\n    map_topic: /cli_test_map\n")
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + os.getpid() % 50))
    out = subprocess.run([sys.executable, "-m", "macronav.cli", "ros", "--policy", "optimistic", "--params",
                          str(params), "--duration", "2"], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    assert "ready" in out.stderr + out.stdout


def test_ros_cli_without_ros_says_what_to_install(monkeypatch, capsys):
    from macronav.cli import main
    from macronav.deploy import ros_node

    monkeypatch.setattr(ros_node, "_ros_available", lambda: False)
    assert main(["ros", "--policy", "optimistic"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith("macronav: error:") and "macronav[ros]" in captured.err


def test_pose_topic_and_fixed_rate(ros, exported):
    """A PoseStamped pose topic instead of odometry, and planning at rate_hz while the robot stands still."""
    node = build_node(Planner(exported), {"pose_topic": "/robot_pose", "rate_hz": 10.0})
    side = Peer(node, "pose_peer", pose_topic="/robot_pose")
    peer, pub_map, pub_pose, pub_goal, waypoints = side.peer, side.pub_map, side.pub_pose, side.pub_goal, side.waypoints
    executor = side.executor
    grid = np.full((60, 80), -1, np.int8)
    grid[10:50, 10:70] = 0
    try:
        assert spin_until(executor, lambda: peer.count_subscribers("/robot_pose") > 0, 5.0)
        pub_map.publish(grid_msg(peer, grid, 0.2, (0.0, 0.0)))
        assert spin_until(executor, lambda: node.grid is not None, 5.0)
        end = time.monotonic() + 1.5
        pub_goal_sent = False
        while time.monotonic() < end:  # keep the pose fresh, as a localisation node would
            pub_pose.publish(pose_msg(peer, (4.1, 4.1)))
            if node.pose is not None and not pub_goal_sent:
                pub_goal.publish(pose_msg(peer, (12.0, 8.0)))
                pub_goal_sent = True
            spin_until(executor, lambda: False, 0.05)
        assert pub_goal_sent and node.status == "planning"
        assert len(waypoints) >= 5, len(waypoints)  # ~10 Hz for over a second
        assert not node.warnings, node.warnings
    finally:
        side.close()
