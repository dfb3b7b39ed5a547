"""The view a Meshcat animation opens on (``rrc-drake reproduce --animate``).

Meshcat's default camera looks from far along the world x axis, so it sees the paper's planar arm (which
moves in the world x–z plane) obliquely. :func:`frame_camera` sets a view that shows the motion:

- a planar x–z arm (:func:`rrc_drake.figures.planar.is_planar_xz`): Meshcat's 2-D render mode, an orthographic
  camera on the −y side looking along +y (x to the right, z up, as in the paper's figures), framing the
  poses the arm reaches (or, before a run, its pose at θ(0), the desired tip path and a margin of a third of
  its reach);
- any other arm (the Panda on its table): the default perspective camera, placed in front of, beside and
  above the arm so that it frames the arm, the tip's desired path on the table, and the poses it reaches.

The desired tip path is drawn as a line on the wall or table (``/rrc_drake/desired_path``), so that the
task is visible in the animation too.

Call it after the diagram with the MeshcatVisualizer is built and before ``meshcat.StaticHtml()`` (the saved
page keeps the camera), for every animation: ``meshcat.Delete()`` removes the line, and the planar and spatial
views differ.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.geometry import Meshcat, Rgba
from pydrake.math import RigidTransform

from rrc_drake.figures.planar import ArmPoints, is_planar_xz, reach_limits
from rrc_drake.scenario.schema import Scenario, wall_surface_coordinates
from rrc_drake.systems.trajectory import DesiredTrajectory

#: The window aspect (width / height) the view is centred for: the size `make check-browser` renders at.
ASPECT = 1000.0 / 700.0
#: The narrowest aspect the framed region is made to fit. Meshcat keeps an orthographic camera's left, top
#: and bottom edges when the window is resized and moves its right edge (``right = left + width·(top −
#: bottom)/height``), so a window narrower than (FIT_ASPECT + ASPECT)/2 ≈ 1.29 would cut the right side.
FIT_ASPECT = 1.15
#: Meshcat's default perspective camera's vertical field of view [deg].
FOV_DEG = 75.0
#: Where the perspective camera looks from, relative to its target (front-right, above; normalized).
VIEW_DIRECTION = np.array([0.45, -1.0, 0.7])
#: The path of the desired-path line in Meshcat's scene tree.
DESIRED_PATH = "/rrc_drake/desired_path"
#: The camera distance over the one at which the bounding sphere of the framed points just fits the view
#: (the link visuals are thicker than their joint points).
MARGIN = 1.4


def _desired_path_world(scenario: Scenario, x_d: np.ndarray | None) -> np.ndarray | None:
    """The desired tip path (N×3, world) on the wall: x_d(t) from the trajectory, or ``x_d`` if given."""
    frame = scenario.task_frame
    if not frame.l_p:
        return None
    if x_d is None:
        trajectory = DesiredTrajectory(frame.l_p, frame.j, scenario.trajectory)
        context = trajectory.CreateDefaultContext()
        port = trajectory.GetOutputPort("x_d")
        x_d = []
        for t in np.linspace(0.0, scenario.duration, 200):
            context.SetTime(t)
            x_d.append(np.array(port.Eval(context), dtype=float))
        x_d = np.array(x_d)
    x_d = np.asarray(x_d, dtype=float).reshape(-1, frame.l_p)
    y = np.hstack([x_d, np.tile(wall_surface_coordinates(scenario), (len(x_d), 1))])
    axes_C = np.vstack([frame.R_CW[: frame.l_p], frame.R_force])
    return frame.p_WCo + y @ axes_C


def _arm_points(arm: ArmPoints, theta0: np.ndarray, theta: np.ndarray | None, count: int = 300) -> np.ndarray:
    """Joint and tip points (k×3, world) at θ(0) and along ``theta`` (a subsample of it)."""
    pts = [arm(np.asarray(theta0, dtype=float))]
    if theta is not None and len(theta):
        theta = np.asarray(theta, dtype=float)
        idx = np.unique(np.linspace(0, len(theta) - 1, min(count, len(theta))).astype(int))
        ok = [i for i in idx if np.all(np.isfinite(theta[i]))]
        if ok:
            pts.append(arm(theta[ok]).reshape(-1, 3))
    return np.vstack(pts)


def planar_view(
    scenario: Scenario,
    theta0: np.ndarray,
    theta: np.ndarray | None = None,
    x_d: np.ndarray | None = None,
    aspect: float = ASPECT,
) -> tuple[np.ndarray, float, float]:
    """(centre (x, z), half width, half height) [m] of the x–z window of a planar arm's animation.

    With ``theta`` (the logged joint trajectory) the window frames every pose reached; without it, θ(0),
    the desired path and the base with a third of the reach around them. The window has the aspect
    ``aspect``; the framed region fits it down to :data:`FIT_ASPECT`.
    """
    arm = ArmPoints(scenario)
    reach = arm.reach(theta0)
    base = arm(np.asarray(theta0, dtype=float))[0]
    pts = _arm_points(arm, theta0, theta)
    desired = _desired_path_world(scenario, x_d)
    if desired is not None:
        pts = np.vstack([pts, desired])
    pad = 0.08 if theta is not None else 0.33
    (x0, x1), (z0, z1) = reach_limits(pts[:, [0, 2]], base[[0, 2]], reach, pad=pad)
    center = np.array([0.5 * (x0 + x1), 0.5 * (z0 + z1)])
    half_h = max(0.5 * (z1 - z0), 0.5 * (x1 - x0) / FIT_ASPECT)
    return center, half_h * aspect, half_h


def spatial_view(
    scenario: Scenario,
    theta0: np.ndarray,
    theta: np.ndarray | None = None,
    x_d: np.ndarray | None = None,
    aspect: float = ASPECT,
) -> tuple[np.ndarray, np.ndarray]:
    """(camera position, target) in world [m] for a perspective view of the arm, its desired path and the
    poses it reaches: the target is the centre of their bounding box, the camera along
    :data:`VIEW_DIRECTION` far enough that the box's bounding sphere fits the field of view."""
    arm = ArmPoints(scenario)
    pts = _arm_points(arm, theta0, theta)
    desired = _desired_path_world(scenario, x_d)
    if desired is not None:
        pts = np.vstack([pts, desired])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    target = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.1)
    half_fov = math.radians(FOV_DEG) / 2
    half = min(half_fov, math.atan(math.tan(half_fov) * aspect))  # the narrower of the two directions
    distance = MARGIN * radius / math.sin(half)
    direction = VIEW_DIRECTION / np.linalg.norm(VIEW_DIRECTION)
    return target + distance * direction, target


def frame_camera(
    meshcat: Meshcat,
    scenario: Scenario,
    theta0: np.ndarray,
    theta: np.ndarray | None = None,
    *,
    x_d: np.ndarray | None = None,
    draw_desired_path: bool = True,
) -> None:
    """Sets the view of the module docstring on ``meshcat`` for ``scenario`` (and draws the desired path).

    Args:
        theta0: θ(0) [rad].
        theta: the run's logged joint trajectory (N×n), if known: the view then frames every pose reached.
        x_d: the run's logged desired path (N×l_p), if known (else it is evaluated from the trajectory).
        draw_desired_path: draw x_d(t) on the wall or table as a line.
    """
    theta0 = np.asarray(theta0, dtype=float)
    desired = _desired_path_world(scenario, x_d)
    if draw_desired_path and desired is not None:
        lifted = desired + 1e-3 * np.asarray(scenario.plant.wall.unit_normal, dtype=float)
        meshcat.SetLine(DESIRED_PATH, np.asfortranarray(lifted.T), 3.0, Rgba(0.1, 0.6, 0.1, 1.0))
    if is_planar_xz(scenario, theta0):
        center, half_w, half_h = planar_view(scenario, theta0, theta, x_d)
        camera = np.array([center[0], -10.0, center[1]])
        target = np.array([center[0], 0.0, center[1]])
        # 2-D mode: orthographic, looking along +Cy = +Wy; the window is given about the camera's axis.
        meshcat.Set2dRenderMode(
            X_WC=RigidTransform(camera), xmin=-half_w, xmax=half_w, ymin=-half_h, ymax=half_h
        )
        meshcat.SetCameraPose(camera, target)  # the orbit controls' target too: the view stays face-on
    else:
        meshcat.ResetRenderMode()
        camera, target = spatial_view(scenario, theta0, theta, x_d)
        meshcat.SetCameraPose(camera, target)


__all__ = ["frame_camera", "planar_view", "spatial_view"]
