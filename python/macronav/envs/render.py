"""RGB pictures of a navigation state: truth, belief, trajectory, candidates, graph and goal."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from PIL import Image, ImageDraw

from macronav import core

if TYPE_CHECKING:
    from macronav.envs.nav_env import NavEnv

# colours (RGB)
TRUTH_FREE = (205, 205, 205)  # not yet seen floor
TRUTH_WALL = (120, 120, 120)  # not yet seen wall
SEEN_FREE = (255, 255, 255)
SEEN_WALL = (20, 20, 20)
FRONTIER = (255, 170, 0)
TRAJECTORY = (220, 30, 30)
EDGE = (120, 160, 255)
CANDIDATE = (30, 90, 230)
ROBOT = (200, 0, 200)
GOAL = (0, 170, 0)


def map_image(truth: np.ndarray, belief: np.ndarray, frontier: np.ndarray | None = None) -> np.ndarray:
    """uint8 (H, W, 3): seen cells in strong colours over the faded ground truth."""
    img = np.empty(truth.shape + (3,), dtype=np.uint8)
    img[:] = TRUTH_FREE
    img[core.occupied_mask(truth)] = TRUTH_WALL
    img[core.free_mask(belief)] = SEEN_FREE
    img[core.occupied_mask(belief)] = SEEN_WALL
    if frontier is not None:
        img[frontier] = FRONTIER
    return img


def render_state(env: "NavEnv", scale: int | None = None) -> np.ndarray:
    """uint8 (H*scale, W*scale, 3) frame of ``env``'s current state (scale defaults to at least ~900 px width):
    unseen truth faded (floor light grey, walls grey), seen floor white, seen walls black, frontier cells orange,
    kNN edges light blue, candidates blue, driven path red (start: red square), robot magenta, goal green."""
    truth, belief = env.truth, env.belief
    h, w = truth.shape
    if scale is None:
        scale = max(1, -(-900 // w))
    img = Image.fromarray(map_image(truth, belief, env.frontier)).resize((w * scale, h * scale), Image.NEAREST)
    draw = ImageDraw.Draw(img)

    def px(p):
        return (float(p[0]) * scale, float(p[1]) * scale)

    snapshot = env.nodes  # the current decision's read-only node set
    nodes, adjacency = snapshot.node_xy, snapshot.adjacency
    for i, j in zip(*np.nonzero(np.triu(adjacency))):
        draw.line([px(nodes[i]), px(nodes[j])], fill=EDGE, width=1)
    traj = env.trajectory
    if len(traj) > 1:
        draw.line([px(p) for p in traj], fill=TRAJECTORY, width=max(1, scale))
    r = max(2, scale * 1.5)
    for p in nodes[1:-1]:
        if np.isfinite(p[0]):
            x, y = px(p)
            draw.ellipse([x - r, y - r, x + r, y + r], fill=CANDIDATE)
    sx, sy = px(traj[0])
    draw.rectangle([sx - 1.5 * r, sy - 1.5 * r, sx + 1.5 * r, sy + 1.5 * r], fill=TRAJECTORY)
    gx, gy = px(env.goal_xy)
    draw.ellipse([gx - 2 * r, gy - 2 * r, gx + 2 * r, gy + 2 * r], fill=GOAL)
    rx, ry = px(env.robot_xy)
    draw.ellipse([rx - 1.5 * r, ry - 1.5 * r, rx + 1.5 * r, ry + 1.5 * r], fill=ROBOT)
    # the goal as a ring on top, so it stays visible once the robot stands on it
    draw.ellipse([gx - 3 * r, gy - 3 * r, gx + 3 * r, gy + 3 * r], outline=GOAL, width=max(2, scale))
    return np.asarray(img, dtype=np.uint8).copy()


def save_png(frame: np.ndarray, path) -> None:
    Image.fromarray(frame).save(path)


def save_gif(frames: list[np.ndarray], path, fps: float = 4.0, max_width: int = 640) -> None:
    """An animated GIF of ``frames`` (downscaled to ``max_width`` px to keep it small)."""
    if not frames:
        raise ValueError("frames is empty")
    images = []
    for f in frames:
        im = Image.fromarray(f)
        if im.width > max_width:
            im = im.resize((max_width, round(im.height * max_width / im.width)), Image.BILINEAR)
        images.append(im.convert("P", palette=Image.ADAPTIVE, colors=64))
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0, optimize=False)
