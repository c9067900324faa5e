"""Where the pads of a surface grasp sit: one flat rectangular pad per hand, between the hand's
grasp point and the face of the box it presses ([grasp] contact = "surface").

At the initial configuration q0, with p_a, p_b the grasp points (the hand frames' origins):

- e = (p_b - p_a) / |p_b - p_a|; pad a presses along n_a = +e, pad b along n_b = -e;
- the tangents: t1 = the object axis most nearly perpendicular to e, made perpendicular to e;
  t2 = e x t1. For a box held across two opposite faces, the pad's edges are then parallel to the
  face's edges;
- the pad frame of hand i: origin at the grasp point, axes (t1, t2, n_a) for pad a and
  (t1, -t2, n_b) for pad b (right-handed, z into the object); pad_half_size is along (x, y);
- the face: where the ray p_i + s n_i enters the object's box; ``face_distance`` = s [m].

The pad is fixed to the hand (a body of its own in MuJoCo, ``bimanual.sim.mujoco_model``), so it
keeps this placement in the hand frame as the arms move. The controller's model of the pad is
centred on the grasp point; the pad's surface lies ``face_distance`` further along n_i (about
1.2 cm in ``baxter_box``: the hands are 0.474 m apart, the box 0.45 m wide).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual._core import InvalidArgumentError

#: A pad whose normal is further than this from the normal of the face it presses touches it at
#: an edge, not over its surface [rad].
MAX_PAD_TILT_RAD = np.radians(1.0)


class PadPlacementError(InvalidArgumentError):
    """The pads cannot press two faces flat; ``key`` names the [grasp] key at fault."""

    def __init__(self, key: str, detail: str):
        super().__init__(f"[grasp] {key}: {detail}")
        self.key, self.detail = key, detail


@dataclass(frozen=True)
class Pad:
    """One pad at the initial configuration (world frame)."""

    name: str  #: "a" or "b", the hand
    T: np.ndarray  #: (4, 4) the pad frame: origin at the grasp point, axes (t1, +-t2, n)
    face_distance: float  #: [m] from the grasp point to the face, along n
    face_axis: int  #: the object axis (0, 1, 2) normal to the pressed face

    @property
    def normal(self) -> np.ndarray:
        """(3) n_i, world, pointing into the object."""
        return self.T[:3, 2]


def _ray_into_box(c: np.ndarray, d: np.ndarray, h: np.ndarray) -> tuple[float, float, int]:
    """(s_enter, s_exit, axis of the entry face) of the ray c + s d through the box |x| <= h."""
    with np.errstate(divide="ignore", invalid="ignore"):
        s1, s2 = (-h - c) / d, (h - c) / d
    lo = np.where(np.abs(d) > 1e-15, np.minimum(s1, s2), np.where(np.abs(c) <= h, -np.inf, np.inf))
    hi = np.where(np.abs(d) > 1e-15, np.maximum(s1, s2), np.where(np.abs(c) <= h, np.inf, -np.inf))
    axis = int(np.argmax(lo))
    return float(lo[axis]), float(np.min(hi)), axis


def pad_frames(setup, half_size) -> tuple[Pad, Pad]:
    """The two pads of ``setup`` (a ``bimanual.sim.setup.Setup`` with a box ``object_size``) at q0.

    Raises PadPlacementError (an InvalidArgumentError) when the pads cannot press two faces flat:
    no box size, a grasp point inside the box, the line between the grasp points tilted from a
    face's normal by more than ``MAX_PAD_TILT_RAD``, or a pad reaching over its face's edge."""
    what = "'surface'"
    if setup.object_size is None:
        raise PadPlacementError("contact", f"{what} expects a box object ([object] size): the pads "
                                f"press its faces")
    h = 0.5 * np.asarray(setup.object_size, dtype=float)  # (3) half sides, object frame
    half = np.asarray(half_size, dtype=float)  # (2) along t1, t2
    T_o = np.asarray(setup.T_o0, dtype=float)
    R_o, p_o = T_o[:3, :3], T_o[:3, 3]
    hands = [np.asarray(T) for T in setup.system.hand_poses(np.asarray(setup.q0))]
    p_a, p_b = hands[0][:3, 3], hands[1][:3, 3]
    e = (p_b - p_a) / np.linalg.norm(p_b - p_a)  # (3) world
    axis = R_o[:, int(np.argmin(np.abs(R_o.T @ e)))]
    t1 = axis - (axis @ e) * e
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(e, t1)
    pads = []
    for name, p, n, t2_i in (("a", p_a, e, t2), ("b", p_b, -e, -t2)):
        c, d = R_o.T @ (p - p_o), R_o.T @ n  # the ray in the object frame
        s_in, s_out, face = _ray_into_box(c, d, h)
        if not s_in <= s_out or not np.isfinite(s_in):
            raise PadPlacementError("contact", f"{what}: the line between the grasp points misses "
                                               f"the object's box {(2 * h).tolist()} m")
        if s_in <= 0.0:
            raise PadPlacementError(
                "contact", f"{what}: grasp point {name} is inside the object's box (it is "
                f"{-s_in * 1e3:.3g} mm behind the face it should press): a pad needs room between "
                f"hand and face; expected hands further apart than the box")
        tilt = float(np.arccos(min(1.0, abs(d[face]))))
        if tilt > MAX_PAD_TILT_RAD:
            raise PadPlacementError(
                "contact", f"{what}: the line between the grasp points is {np.degrees(tilt):.3g} "
                f"deg from the normal of the face pad {name} presses (at most "
                f"{np.degrees(MAX_PAD_TILT_RAD):g} deg: a tilted pad touches at an edge)")
        hit = c + s_in * d  # the pad centre on the face, object frame
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = np.column_stack([t1, t2_i, n]), p
        # the pad's half extent along each object axis, within the face's plane
        reach = np.abs(R_o.T @ t1) * half[0] + np.abs(R_o.T @ t2_i) * half[1]
        reach[face] = 0.0
        if np.any(np.abs(hit) + reach > h + 1e-9):
            raise PadPlacementError(
                "pad_half_size", f"pad {name} ({half.tolist()} m) reaches over the edge of the "
                f"face it presses (a face of {(2 * np.delete(h, face)).tolist()} m, the pad "
                f"centred {np.round(np.delete(hit, face), 4).tolist()} m from its centre)")
        pads.append(Pad(name=name, T=T, face_distance=float(s_in), face_axis=face))
    return pads[0], pads[1]
