"""Rollouts: each a polyline with its states as dots and its start marked, and an agent (a car
oriented by its heading for Dubins, a ball otherwise) animated along it, one state per time
step, on the same clock as the moving obstacles."""

from __future__ import annotations

import numpy as np

from ._data import Rollout, ViewData
from .scene_objects import TRAJECTORY_COLORS, extent, plane_thickness, rotation_z, to_view, translation


def _rgb(color: int) -> np.ndarray:
    return np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255], dtype=np.float32) / 255


def car_mesh(length: float):
    """A car pointing along +x: a body with a wedge for a bonnet (trimesh boxes and a cone)."""
    import trimesh

    body = trimesh.creation.box(extents=[0.7 * length, 0.5 * length, 0.25 * length])
    body.apply_translation([-0.15 * length, 0, 0.125 * length])
    nose = trimesh.creation.cone(radius=0.25 * length, height=0.5 * length, sections=12)
    nose.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    nose.apply_translation([0.2 * length, 0, 0.125 * length])
    mesh = trimesh.util.concatenate([body, nose])
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def _path_height(data: ViewData) -> float:
    return 1.5 * plane_thickness(data) if data.mode == "plane" else 0.0


def draw_rollout(vis, data: ViewData, i: int, rollout: Rollout, animation, frames_per_step: float,
                 end_step: int) -> None:
    """Rollout i under `trajectories/rollout_i`: path, dots, start, agent and its keyframes; the
    agent rests on its last state until `end_step` so every clip has the same length."""
    import meshcat.geometry as g

    color = TRAJECTORY_COLORS[i % len(TRAJECTORY_COLORS)]
    size = extent(data)
    points = to_view(data, rollout.states, z=_path_height(data))
    node = vis[f"trajectories/rollout_{i}"]
    node["path"].set_object(g.Line(g.PointsGeometry(points.T.astype(np.float32)),
                                   g.LineBasicMaterial(color=color, linewidth=2)))
    dots = np.tile(_rgb(color)[:, None], (1, len(points)))
    node["states"].set_object(g.Points(g.PointsGeometry(points.T.astype(np.float32), color=dots),
                                       g.PointsMaterial(size=0.012 * size)))
    node["start"].set_object(g.Sphere(0.022 * size), g.MeshLambertMaterial(color=color))
    node["start"].set_transform(translation(points[0]))
    agent = node["agent"]
    heading = data.heading_axis
    if heading is not None:
        vertices, faces = car_mesh(0.07 * size)
        agent.set_object(g.TriangularMeshGeometry(vertices, faces), g.MeshLambertMaterial(color=color))
    else:
        agent.set_object(g.Sphere(0.03 * size), g.MeshLambertMaterial(color=color))

    def pose(k: int) -> np.ndarray:
        k = min(k, len(points) - 1)
        m = translation(points[k])
        return m @ rotation_z(rollout.states[k, heading]) if heading is not None else m

    agent.set_transform(pose(0))
    steps = sorted(set(range(len(points))) | {max(end_step, len(points) - 1)})
    for k in steps:
        with animation.at_frame(vis, k * frames_per_step) as frame:
            frame[f"trajectories/rollout_{i}/agent"].set_transform(pose(k))


def clip_steps(data: ViewData) -> int:
    """How many time steps the animation runs: the longest rollout, or the horizon without any."""
    return max(len(r.states) - 1 for r in data.rollouts) if data.rollouts else int(data.horizon)


def draw_rollouts(vis, data: ViewData, animation, frames_per_step: float) -> int:
    end_step = clip_steps(data)
    for i, rollout in enumerate(data.rollouts):
        draw_rollout(vis, data, i, rollout, animation, frames_per_step, end_step)
    return len(data.rollouts)
