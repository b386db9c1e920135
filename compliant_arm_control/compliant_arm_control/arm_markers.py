"""ArmPicture (arm_drawing) -> visualization_msgs/MarkerArray for Foxglove and RViz (message classes only, no rclpy).

Every marker has a fixed namespace and id (MARKER_IDS), so viewers replace it in place; `clear_markers`
is the one DELETEALL sent when the arm disappears. z = 0 everywhere: the arm is planar in `arm_base`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from .arm_drawing import ArmPicture, force_colour, moment_arc, stiffness_ellipse

# (namespace, id) of every marker this module publishes; ids are stable across messages.
MARKER_IDS = {
    "limbs": (0, 1, 2),  # actuator side G -> spring start, coloured by force (yellow: saturated)
    "springs": (0, 1, 2),  # zig-zag spring, shorter when compressed
    "limb_forces": (0, 1, 2),  # text F_i [N]
    "stroke_limits": (0,),  # where P_i sits at r_min / r_max with an unloaded spring, per limb
    "pivots": (0,),  # ground and moving pivots
    "moving_link": (0,),
    "effector_frame": (0, 1),  # x (red) and y (green) axes at the reference point
    "wrench": (0, 1, 2),  # force arrow, moment arc, text
    "stiffness_commanded": (0, 1),  # ellipse of the applied K, text
    "stiffness_estimate": (0, 1),  # ellipse of K-hat, text
    "workspace": (0,),  # reachable outline at the home orientation
}

COMMANDED_COLOUR = (0.15, 0.45, 0.95)
ESTIMATE_COLOUR = (1.0, 0.55, 0.0)


@dataclass(frozen=True)
class MarkerStyle:
    """Drawing scales and widths of the markers (parameters of arm_markers)."""

    line_width: float = 0.006  # [m]
    force_scale: float = 0.005  # arrow length per newton [m/N]
    moment_scale: float = 0.5  # arc angle per newton metre [rad/(N m)]
    moment_radius: float = 0.04  # [m]
    stiffness_scale: float = 3.0e-5  # ellipse semi-axis per N/m [m/(N/m)]
    text_size: float = 0.018  # [m]
    axis_length: float = 0.06  # end-effector frame axes [m]


class MarkerPool:
    """One Marker per (namespace, id), reused from message to message with its Points updated in place.

    Building a Marker costs about 90 µs of Python and a Point 3 µs; reusing them makes a 30 Hz publisher a
    fraction of that (benchmarks/bench_marker_cpu.py). rclpy serializes on publish, so reuse is safe.
    """

    def __init__(self) -> None:
        self._markers: dict[tuple[str, int], Marker] = {}

    def get(self, header: Header, ns: str, marker_id: int, kind: int, rgb: Sequence[float], width: float,
            alpha: float = 1.0) -> Marker:
        m = self._markers.get((ns, marker_id))
        if m is None:
            m = self._markers[(ns, marker_id)] = Marker(ns=ns, id=marker_id)
            m.pose.orientation.w = 1.0
        m.header, m.type, m.action = header, kind, Marker.ADD
        m.scale.x = m.scale.y = m.scale.z = float(width)
        c = m.color
        c.r, c.g, c.b, c.a = float(rgb[0]), float(rgb[1]), float(rgb[2]), float(alpha)
        return m


def set_points(marker: Marker, xy: np.ndarray | Sequence[Sequence[float]]) -> None:
    """marker.points = xy (z = 0), reusing the Point objects when the count is unchanged."""
    rows = xy.tolist() if isinstance(xy, np.ndarray) else [[float(v) for v in p] for p in xy]
    points = marker.points
    if len(points) != len(rows):
        marker.points = points = [Point() for _ in rows]
    for p, (x, y) in zip(points, rows, strict=True):
        p.x, p.y = x, y


def line(pool: MarkerPool, header: Header, ns: str, marker_id: int, points: np.ndarray, rgb: Sequence[float],
         width: float, kind: int = Marker.LINE_STRIP, alpha: float = 1.0) -> Marker:
    m = pool.get(header, ns, marker_id, kind, rgb, width, alpha)
    set_points(m, points)
    return m


def arrow(pool: MarkerPool, header: Header, ns: str, marker_id: int, start: Sequence[float], end: Sequence[float],
          rgb: Sequence[float], width: float) -> Marker:
    """ARROW from start to end (points form): shaft `width`, head twice as wide, 3 widths long."""
    m = line(pool, header, ns, marker_id, np.array([start, end], float), rgb, width, Marker.ARROW)
    m.scale.y, m.scale.z = 2.0 * width, 3.0 * width
    return m


def text(pool: MarkerPool, header: Header, ns: str, marker_id: int, where: Sequence[float], words: str, size: float,
         rgb: Sequence[float] = (0.1, 0.1, 0.1)) -> Marker:
    m = pool.get(header, ns, marker_id, Marker.TEXT_VIEW_FACING, rgb, size)
    m.pose.position.x, m.pose.position.y = float(where[0]), float(where[1])
    m.text = words
    return m


def delete(pool: MarkerPool, header: Header, ns: str, marker_id: int) -> Marker:
    m = pool.get(header, ns, marker_id, Marker.LINE_STRIP, (0.0, 0.0, 0.0), 0.0)
    m.action = Marker.DELETE
    m.points = []
    return m


def limb_markers(pool: MarkerPool, header: Header, picture: ArmPicture, force_range: float,
                 saturated: Sequence[bool], style: MarkerStyle) -> list[Marker]:
    """Per limb: actuator line, spring zig-zag, force text; then the stroke limits and the pivots."""
    out, stroke, pivots = [], [], []
    for i, limb in enumerate(picture.limbs):
        rgb = force_colour(limb.force, force_range, bool(saturated[i]))
        out.append(line(pool, header, "limbs", i, np.array([limb.ground, limb.spring[0]]), rgb,
                        1.6 * style.line_width))
        out.append(line(pool, header, "springs", i, limb.spring, rgb, 0.6 * style.line_width))
        middle = 0.5 * (limb.ground + limb.moving)
        label = f"F{i + 1} {limb.force:+.1f} N" + (" SAT" if saturated[i] else "")
        out.append(text(pool, header, "limb_forces", i, middle, label, style.text_size))
        stroke += [limb.stroke_ends[0], limb.stroke_ends[1]]
        pivots += [limb.ground, limb.moving]
    out.append(line(pool, header, "stroke_limits", 0, np.array(stroke), (0.2, 0.7, 0.3), 3.0 * style.line_width,
                    Marker.LINE_LIST, alpha=0.45))
    out.append(line(pool, header, "pivots", 0, np.array(pivots), (0.15, 0.15, 0.15), 2.5 * style.line_width,
                    Marker.SPHERE_LIST))
    return out


def effector_markers(pool: MarkerPool, header: Header, picture: ArmPicture, style: MarkerStyle) -> list[Marker]:
    """Moving link, end-effector frame, external force arrow, moment arc and wrench text."""
    x, y, theta = picture.pose
    c, s = math.cos(theta), math.sin(theta)
    fx, fy, mz = picture.wrench
    centre = (x, y)
    a = style.axis_length
    out = [
        line(pool, header, "moving_link", 0, picture.link, (0.25, 0.25, 0.25), 2.0 * style.line_width),
        arrow(pool, header, "effector_frame", 0, centre, (x + a * c, y + a * s), (0.9, 0.1, 0.1),
              0.5 * style.line_width),
        arrow(pool, header, "effector_frame", 1, centre, (x - a * s, y + a * c), (0.1, 0.75, 0.1),
              0.5 * style.line_width),
    ]
    force_end = (x + style.force_scale * fx, y + style.force_scale * fy)
    out.append(arrow(pool, header, "wrench", 0, centre, force_end, (0.55, 0.1, 0.65), style.line_width))
    arc = moment_arc(centre, mz, style.moment_radius, style.moment_scale)
    out.append(line(pool, header, "wrench", 1, arc, (0.55, 0.1, 0.65), 0.6 * style.line_width))
    words = f"F ({fx:+.2f}, {fy:+.2f}) N  M {mz:+.3f} N·m"
    out.append(text(pool, header, "wrench", 2, (x, y - 0.05), words, style.text_size, (0.45, 0.05, 0.55)))
    return out


def stiffness_markers(pool: MarkerPool, header: Header, ns: str, centre: Sequence[float], stiffness: Sequence[float] | None,
                      label: str, rgb: Sequence[float], style: MarkerStyle, offset: float) -> list[Marker]:
    """Force ellipse of K_tt (arm_drawing.stiffness_ellipse) and a text; DELETEs when there is no K."""
    if stiffness is None:
        return [delete(pool, header, ns, 0), delete(pool, header, ns, 1)]
    try:
        ellipse = stiffness_ellipse(stiffness, centre, style.stiffness_scale, points=36)
    except ValueError:
        return [delete(pool, header, ns, 0), text(pool, header, ns, 1, (centre[0], centre[1] + offset),
                                                  f"{label}: not finite or too large to draw", style.text_size, rgb)]
    k = np.asarray(stiffness, float).reshape(3, 3)
    note = "" if ellipse.definite else " (indefinite: |λ| drawn)"
    words = (f"{label}: Kxx {k[0, 0]:.4g} Kxy {k[0, 1]:.4g} Kyy {k[1, 1]:.4g} N/m, "
             f"Kθθ {k[2, 2]:.4g} N·m/rad{note}")
    return [line(pool, header, ns, 0, ellipse.outline, rgb, 0.8 * style.line_width),
            text(pool, header, ns, 1, (centre[0], centre[1] + offset), words, style.text_size, rgb)]


def arm_markers(header: Header, picture: ArmPicture, *, force_range: float, saturated: Sequence[bool],
                commanded: Sequence[float] | None, estimate: Sequence[float] | None, workspace: np.ndarray | None,
                style: MarkerStyle, pool: MarkerPool | None = None) -> MarkerArray:
    """The whole picture as one MarkerArray (every namespace of MARKER_IDS, action ADD or DELETE); a publisher
    passes its own `pool` so the messages' objects are reused."""
    pool = MarkerPool() if pool is None else pool
    centre = picture.pose[:2]
    markers = limb_markers(pool, header, picture, force_range, saturated, style)
    markers += effector_markers(pool, header, picture, style)
    markers += stiffness_markers(pool, header, "stiffness_commanded", centre, commanded, "K applied", COMMANDED_COLOUR,
                                 style, 0.16)
    markers += stiffness_markers(pool, header, "stiffness_estimate", centre, estimate, "K̂ estimate", ESTIMATE_COLOUR,
                                 style, 0.135)
    if workspace is not None:  # static: a publisher may send it now and then only (it persists in viewers)
        markers.append(line(pool, header, "workspace", 0, workspace, (0.4, 0.4, 0.4), 0.5 * style.line_width))
    return MarkerArray(markers=markers)


def clear_markers(header: Header) -> MarkerArray:
    """One DELETEALL: the arm is gone (no limb states); viewers drop every marker of this publisher."""
    return MarkerArray(markers=[Marker(header=header, action=Marker.DELETEALL)])
