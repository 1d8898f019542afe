"""Deployment: a trained policy as an ONNX artefact, a torch-free planner, and a ROS 2 node.

- :mod:`macronav.deploy.export`: ``macronav export --policy checkpoint:PATH --out DIR`` (needs torch and onnx);
- :class:`macronav.deploy.Planner`: one decision from a map, a pose and a goal (core, numpy, onnxruntime);
- :mod:`macronav.deploy.policy`: ``macronav eval --policy onnx:DIR`` (the exported network in the normal harness);
- :mod:`macronav.deploy.ros_node`: ``macronav ros --policy ... --params FILE.yaml`` (needs the ``[ros]`` extra).

Importing this package imports neither torch nor rclpy.
"""

from __future__ import annotations

__all__ = ["Planner"]


def __getattr__(name: str):
    if name == "Planner":
        from macronav.deploy.planner import Planner  # noqa: PLC0415

        return Planner
    raise AttributeError(name)
