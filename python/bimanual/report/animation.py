"""Animations of a run through ``matplotlib.animation``: a GIF (``PillowWriter``) and, where ffmpeg
is installed, an MP4 (``FFMpegWriter``).

- ``planar_motion``: the paper's planar arms, the object box and the CoM's trace (motion.gif).
- ``scenario_motion``: MuJoCo's offscreen frames shown through an ``imshow`` artist; where MuJoCo
  cannot render (no OpenGL context for ``MUJOCO_GL``), a matplotlib 3-D figure: equal axes in
  metres, the arms' links from Pinocchio's forward kinematics, the hands, the object's box at its
  pose. It also writes a still, motion_frame.png.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pinocchio as pin
from matplotlib import animation
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from bimanual._core import InvalidArgumentError
from bimanual.report.style import num, plt, subplots
from bimanual.sim.log import Log
from bimanual.sim.setup import Setup
from bimanual.systems import to_pinocchio

ARM_COLORS = ("tab:blue", "tab:green")
#: The box of an object without a size: its extent over the grasp points, at least this [m].
MIN_BOX_SIDE_M = 0.05


def frame_indices(n: int, frames: int) -> np.ndarray:
    """Up to ``frames`` (>= 2) log rows spread evenly over n rows, first and last included."""
    return np.unique(np.linspace(0, n - 1, max(int(frames), 2)).round().astype(int))


def frames_per_second(t: np.ndarray, idx: np.ndarray) -> float:
    """Real time where possible, at most 50 frames per second (GIF delays are >= 20 ms)."""
    span = float(t[idx[-1]] - t[idx[0]]) if len(idx) > 1 else 0.0
    return min(50.0, (len(idx) - 1) / span) if span > 0 else 10.0


def time_stamps(t: np.ndarray, idx: np.ndarray) -> list[str]:
    """"t = 0.25 s" per frame, with the decimals that tell consecutive frames apart."""
    dt = np.min(np.diff(t[idx])) if len(idx) > 1 else 1.0
    decimals = max(2, int(np.ceil(-np.log10(dt))) if dt > 0 else 2)
    return [f"t = {t[k]:.{decimals}f} s" for k in idx]


def ffmpeg_available() -> bool:
    return animation.writers.is_available("ffmpeg")


def save_animation(fig, update, n_frames: int, path: Path, fps: float, dpi: float) -> None:
    """Draw ``update(i)`` for i < n_frames into ``path``: .gif with PillowWriter, .mp4 with
    FFMpegWriter (InvalidArgumentError when ffmpeg is not installed). Closes nothing."""
    path = Path(path)
    if path.suffix == ".gif":
        writer = animation.PillowWriter(fps=fps)
    elif path.suffix == ".mp4":
        if not ffmpeg_available():
            raise InvalidArgumentError(f"{path.name}: an MP4 needs ffmpeg, which matplotlib does not "
                                       "find; write a .gif instead")
        writer = animation.FFMpegWriter(fps=fps)
    else:
        raise InvalidArgumentError(f"path: expected a .gif or .mp4 file, got {path.name!r}")
    anim = animation.FuncAnimation(fig, update, frames=n_frames, init_func=lambda: (), blit=False,
                                   repeat=False, cache_frame_data=False)
    anim.save(str(path), writer=writer, dpi=dpi)


# --- the robot as sticks -----------------------------------------------------------------------
class Skeleton:
    """Each arm as the chain of joint origins from its first joint to its hand frame (Pinocchio's
    forward kinematics of the system's robot)."""

    def __init__(self, system):
        self.model = to_pinocchio(system)
        self.data = self.model.createData()
        self.hands = [self.model.getFrameId(name) for name in (system.frame_a, system.frame_b)]
        self.chains = []
        for fid in self.hands:
            frame = self.model.frames[fid]
            j = frame.parentJoint if hasattr(frame, "parentJoint") else frame.parent
            chain = []
            while j > 0:
                chain.append(j)
                j = self.model.parents[j]
            self.chains.append(chain[::-1])

    def arms(self, q: np.ndarray) -> list[np.ndarray]:
        """Per arm, (m, 3) points: its joints' origins, then its hand [m]."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return [np.array([self.data.oMi[j].translation for j in chain]
                         + [self.data.oMf[fid].translation])
                for chain, fid in zip(self.chains, self.hands)]


def box_size(system, size=None) -> np.ndarray:
    """The object's box [m]: ``size``, else the extent of the grasp points about the CoM."""
    if size is not None:
        return np.asarray(size, dtype=float)
    o = system.object
    p = np.abs(np.array([np.asarray(o.grasp_a)[:3, 3], np.asarray(o.grasp_b)[:3, 3]]))
    return np.maximum(2 * p.max(axis=0), MIN_BOX_SIDE_M)


def box_corners(T: np.ndarray, size) -> np.ndarray:
    """(8, 3) corners of a box of edge lengths ``size`` centred at the pose T (4, 4)."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return (signs * (0.5 * np.asarray(size))) @ T[:3, :3].T + T[:3, 3]


_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
_OUTLINE = (0, 4, 6, 2, 0)  # the face z = -size/2: what the plane shows


# --- the planar study: motion.gif --------------------------------------------------------------
def planar_motion(log: Log, system, reference, path: Path, frames: int, dpi: int, title: str) -> int:
    """Arms, object box and CoM trace of a planar run along ``reference``; returns the frames."""
    skel = Skeleton(system)
    size = box_size(system)
    fig, ax = subplots(figsize=(5, 4.2))
    tt = np.linspace(0, reference.duration, 300)
    ref = np.array([reference.sample(t)[0] for t in tt])
    ax.plot(ref[:, 0], ref[:, 1], "k--", lw=0.8, label="reference of the CoM")
    (trace,) = ax.plot([], [], color="tab:red", lw=1.0, label="object CoM")
    (base,) = ax.plot([], [], color="0.5", lw=4, solid_capstyle="round")
    arms = [ax.plot([], [], "-o", color=c, lw=3, ms=4, label=f"arm {n}")[0]
            for c, n in zip(ARM_COLORS, ("a", "b"))]
    (body,) = ax.plot([], [], color="tab:brown", lw=2, label="object")
    (com,) = ax.plot([], [], "x", color="tab:red", ms=7)
    stamp = ax.text(0.02, 0.96, "", transform=ax.transAxes, va="top")
    points = np.vstack([p for q in log.q[:: max(len(log.t) // 50, 1)] for p in skel.arms(q)])
    lo, hi = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    lo = np.minimum(lo, ref[:, :2].min(axis=0)) - 0.15
    hi = np.maximum(hi, ref[:, :2].max(axis=0)) + 0.15
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(min(lo[1], -0.1), hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper right", fontsize=6)
    ax.set_title(title, fontsize=8)
    fig.canvas.draw()
    fig.set_layout_engine("none")  # keep the axes still from frame to frame
    idx = frame_indices(len(log.t), frames)
    stamps = time_stamps(log.t, idx)
    p_o = log.p_o

    def update(i):
        k = idx[i]
        points = skel.arms(log.q[k])
        for line, pts in zip(arms, points):
            line.set_data(pts[:, 0], pts[:, 1])
        base.set_data([points[0][0, 0], points[1][0, 0]], [points[0][0, 1], points[1][0, 1]])
        c = box_corners(log.T_o[k], size)[list(_OUTLINE)]
        body.set_data(c[:, 0], c[:, 1])
        com.set_data([p_o[k, 0]], [p_o[k, 1]])
        trace.set_data(p_o[: k + 1, 0], p_o[: k + 1, 1])
        stamp.set_text(stamps[i])
        return (base, *arms, body, com, trace, stamp)

    save_animation(fig, update, len(idx), path, frames_per_second(log.t, idx), dpi)
    plt.close(fig)
    return len(idx)


# --- scenarios: MuJoCo frames, or a matplotlib 3-D figure --------------------------------------
def mujoco_frames(log: Log, setup: Setup, idx: np.ndarray, size: tuple[int, int]) -> list[np.ndarray]:
    """RGB images (h, w, 3) of the logged rows ``idx`` from MuJoCo's offscreen renderer."""
    import mujoco

    from bimanual.sim.mujoco_plant import MujocoPlant

    plant = MujocoPlant(setup)
    m = plant.model
    renderer = mujoco.Renderer(m, height=size[1], width=size[0])
    try:
        cam = mujoco.MjvCamera()
        p_o = np.asarray(setup.T_o0)[:3, 3]
        cam.lookat[:] = 0.5 * p_o + np.array([0.0, 0.0, 0.1])  # between the robot's root and the box
        cam.distance = 2.0 + np.linalg.norm(p_o)
        cam.azimuth, cam.elevation = 215.0, -25.0
        if setup.planar:  # the plane x-y, gravity along -y: look along -z, y up
            cam.lookat[:] = [p_o[0], 0.6 * p_o[1], 0.0]
            cam.distance, cam.azimuth, cam.elevation = 2.4, 90.0, -89.9
        m.vis.headlight.ambient[:] = 0.45
        m.vis.headlight.diffuse[:] = 0.6
        opt = mujoco.MjvOption()
        opt.sitegroup[:] = 1
        images = []
        for k in idx:
            plant.set_configuration(log.q[k], log.T_o[k])
            renderer.update_scene(plant.data, camera=cam, scene_option=opt)
            images.append(renderer.render().copy())
        return images
    finally:
        renderer.close()


def image_player(images: list[np.ndarray], stamps: list[str], dpi: int):
    """(figure, update) showing ``images`` one per frame at their pixel size, time stamped."""
    h, w = images[0].shape[:2]
    fig = plt.figure(figsize=(w / dpi, h / dpi), dpi=dpi, layout="none")
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    art = ax.imshow(images[0], interpolation="nearest")
    stamp = ax.text(0.02, 0.96, "", transform=ax.transAxes, va="top", fontsize=8, color="k",
                    bbox=dict(facecolor="white", alpha=0.6, lw=0))

    def update(i):
        art.set_data(images[i])
        stamp.set_text(stamps[i])
        return art, stamp

    return fig, update


def stick_figure_3d(log: Log, setup: Setup, idx: np.ndarray, dpi: int, note: str = ""):
    """(figure, update): the arms' links and hands, the object's box and its CoM's trace in 3-D,
    equal axes in metres."""
    skel = Skeleton(setup.system)
    size = box_size(setup.system, setup.object_size)
    arms = [skel.arms(log.q[k]) for k in idx]
    boxes = [box_corners(log.T_o[k], size) for k in idx]
    pts = np.vstack([np.vstack(a) for a in arms] + boxes)
    lo, hi = pts.min(axis=0) - 0.05, pts.max(axis=0) + 0.05
    span = np.maximum(hi - lo, 0.1)
    mid = 0.5 * (lo + hi)
    lo, hi = mid - span / 2, mid + span / 2
    fig = plt.figure(figsize=(7.5, 5.6), dpi=dpi, layout="none")
    ax = fig.add_axes((0.0, 0.02, 0.76, 0.88), projection="3d")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(span)  # one metre is as long on every axis
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.zaxis.set_rotate_label(False)
    ax.set_zlabel("z [m]", rotation=90)
    if setup.planar:  # seen from +z, x to the right, y up
        ax.view_init(elev=90, azim=-90)
        ax.set_proj_type("ortho")
        ax.set_zticks([])
        ax.set_zlabel("")
    else:
        ax.view_init(elev=20, azim=-135)
    (base,) = ax.plot([], [], [], color="0.5", lw=4, solid_capstyle="round", label="base: first joints")
    links = [ax.plot([], [], [], "-o", color=c, lw=2.5, ms=3, label=f"arm {n}")[0]
             for c, n in zip(ARM_COLORS, ("a", "b"))]
    hands = [ax.plot([], [], [], "s", color=c, ms=8, mec="k", label=f"hand {n}")[0]
             for c, n in zip(ARM_COLORS, ("a", "b"))]
    body = Poly3DCollection([], facecolor="tab:brown", edgecolor="k", alpha=0.35, lw=0.8)
    ax.add_collection3d(body)
    (trace,) = ax.plot([], [], [], color="tab:red", lw=1.0, label="object CoM")
    (com,) = ax.plot([], [], [], "x", color="tab:red", ms=7)
    ax.plot([], [], color="tab:brown", lw=6, alpha=0.5, label=f"object: box\n{_size_text(size)} m")
    fig.legend(loc="upper left", bbox_to_anchor=(0.75, 0.88), fontsize=7)
    fig.suptitle(f"{setup.name}: Pinocchio forward kinematics of the logged q{note}", fontsize=9)
    stamp = fig.text(0.98, 0.95, "", ha="right", va="top", fontsize=9)
    stamps = time_stamps(log.t, idx)
    p_o = log.p_o

    def update(i):
        k = idx[i]
        for line, hand, a in zip(links, hands, arms[i]):
            line.set_data_3d(a[:, 0], a[:, 1], a[:, 2])
            hand.set_data_3d([a[-1, 0]], [a[-1, 1]], [a[-1, 2]])
        roots = np.array([a[0] for a in arms[i]])
        base.set_data_3d(roots[:, 0], roots[:, 1], roots[:, 2])
        body.set_verts([boxes[i][list(f)] for f in _FACES])
        trace.set_data_3d(p_o[: k + 1, 0], p_o[: k + 1, 1], p_o[: k + 1, 2])
        com.set_data_3d([p_o[k, 0]], [p_o[k, 1]], [p_o[k, 2]])
        stamp.set_text(stamps[i])
        return (base, *links, *hands, body, trace, com, stamp)

    return fig, update


def _size_text(size) -> str:
    return " × ".join(num(s) for s in size)


def scenario_motion(log: Log, setup: Setup, out: Path, frames: int, size: tuple[int, int] = (400, 300),
                    dpi: int = 100, mp4: bool | None = None) -> tuple[list[str], str]:
    """motion.gif (and motion.mp4 when ``mp4``, default: when ffmpeg is installed) and the still
    motion_frame.png of a scenario run. Returns (files written, which renderer drew them)."""
    out = Path(out)
    idx = frame_indices(len(log.t), frames)
    try:
        images = mujoco_frames(log, setup, idx, size)
        fig, update = image_player(images, time_stamps(log.t, idx), dpi)
        which = f"MuJoCo offscreen renderer (MUJOCO_GL={os.environ.get('MUJOCO_GL', 'default')})"
    except Exception as e:  # noqa: BLE001 - any failure of OpenGL: draw it with matplotlib
        reason = f"{type(e).__name__}: {e}".strip().splitlines()[0]
        fig, update = stick_figure_3d(log, setup, idx, dpi, " (MuJoCo could not render)")
        which = f"matplotlib 3-D figure (MuJoCo rendering failed: {reason})"
    fps = frames_per_second(log.t, idx)
    files = ["motion.gif"]
    try:
        save_animation(fig, update, len(idx), out / "motion.gif", fps, dpi)
        if mp4 or (mp4 is None and ffmpeg_available()):
            save_animation(fig, update, len(idx), out / "motion.mp4", fps, dpi)
            files.append("motion.mp4")
        update(len(idx) // 2)
        fig.savefig(out / "motion_frame.png", dpi=dpi)  # a still for a README
        files.append("motion_frame.png")
    finally:
        plt.close(fig)
    return files, which
