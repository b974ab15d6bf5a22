"""Pictures of a plan: the arm in 3-D with its frames, the table from above, the joints in time;
the reach map of a plane; an animation. matplotlib is imported here only (``arm plot``,
``arm animate``, ``arm reach``), never by ``arm check``.
"""

from __future__ import annotations

import json

import math

import numpy as np

from ..planning.sampler import sample_pens_mm, tool_tips_mm


PEN_COLOR = "#1f3fbf"
PATH_COLOR = "#888888"
EXECUTED_COLOR = "#d62728"
COLLISION_COLOR = "#ff0000"  # samples within the collision margin of something
AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")  # x red, y green, z blue


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def key_rows(dry, count: int = 8) -> np.ndarray:
    """Rows at the ends of motions, thinned to about ``count`` poses."""
    ends = []
    for i, seg in enumerate(dry.plan.segments):
        rows = np.flatnonzero(dry.samples.segment == i)
        if rows.size and seg.space != "hold":
            ends.append(int(rows[-1]))
    ends = [0] + ends
    if len(ends) > count:
        ends = [ends[int(round(k))] for k in np.linspace(0, len(ends) - 1, count)]
    return np.array(sorted(set(ends)))


def pen_down_mask(checked, dry, tool=None) -> np.ndarray:
    """Samples where the pen touches the paper (the tool at paper height inside a drawing);
    ``tool`` (N, 3) mm: the samples' tool points, when the caller has them already."""
    z_paper = checked.scene.paper_z_mm
    s = dry.samples
    if z_paper is None:
        return np.zeros(len(s), dtype=bool)
    labels = np.array([seg.label for seg in dry.plan.segments] + ["start"])
    drawing = np.isin(labels[s.segment], ["line", "arc"])
    if tool is None:
        tool = tool_tips_mm(checked.robot, dry.plan, s)
    return drawing & (np.abs(tool[:, 2] - z_paper) < 0.5)


def plot_program(checked, dry, title: str, log=None, size=(15, 5.2), dpi=100, geometry: bool = False):
    """The three-panel figure. Returns (figure, {"arm": ax3d, "top": ax, "joints": ax}).

    Samples where the arm (or the cube it carries) comes within the collision margin of something
    are red in both views; ``geometry`` adds the collision model (the arm's capsules at the key
    poses and every scene object) to the 3-D view."""
    from ..planning.collisions import colliding_rows, program_objects

    plt = _mpl()
    robot = checked.robot
    s = dry.samples
    q = np.nan_to_num(s.q)
    tool = tool_tips_mm(robot, dry.plan, s)
    hit = colliding_rows(checked, dry.plan, s)
    fig = plt.figure(figsize=size, dpi=dpi)
    fig.suptitle(title, fontsize=12)
    ax3 = fig.add_subplot(1, 3, 1, projection="3d")
    top = fig.add_subplot(1, 3, 2)
    jt = fig.add_subplot(1, 3, 3)

    # (a) the arm at key poses with every frame's axes, and the tool path
    ax3.plot(tool[:, 0], tool[:, 1], tool[:, 2], color=PATH_COLOR, lw=0.8, label="tool path")
    for row in key_rows(dry):
        frames = robot.frames(q[row:row + 1])[0]
        pts = frames[:, :3, 3]
        ax3.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-o", color="#333333", lw=2, ms=3, alpha=0.7)
        for f in frames[1:]:
            for k in range(3):
                end = f[:3, 3] + f[:3, k] * 20
                ax3.plot(*zip(f[:3, 3], end), color=AXIS_COLORS[k], lw=1)
    if geometry:
        from . import geometry as geo

        geo.draw_objects(ax3, program_objects(checked, dry.plan))
        pen = sample_pens_mm(dry.plan, s)
        for row in key_rows(dry):
            geo.draw_arm(ax3, robot, q[row], float(s.gripper_mm[row]), float(pen[row]))
    if hit.any():
        ax3.scatter(tool[hit, 0], tool[hit, 1], tool[hit, 2], color=COLLISION_COLOR, s=6,
                    label=f"too near something ({hit.sum()} samples)")
    if log is not None:
        ax3.plot(log[:, 0], log[:, 1], log[:, 2], color=EXECUTED_COLOR, lw=0.8, label="executed")
    ax3.set_xlabel("x (mm)")
    ax3.set_ylabel("y (mm)")
    ax3.set_zlabel("z (mm)")
    ax3.set_title("the arm at key poses (x red, y green, z blue)", fontsize=9)
    lim = 300
    ax3.set_xlim(-50, lim)
    ax3.set_ylim(-lim / 2 - 25, lim / 2 + 25)
    ax3.set_zlim(0, 300)
    ax3.legend(loc="upper left", fontsize=7)

    # (b) the table from above: what the pen draws, the spots and where the cubes end up
    down = pen_down_mask(checked, dry)
    top.plot(tool[:, 0], tool[:, 1], color=PATH_COLOR, lw=0.5, alpha=0.6, label="tool path")
    if down.any():
        drawn = np.where(down, tool[:, 1], np.nan)
        top.plot(tool[:, 0], drawn, color=PEN_COLOR, lw=2, label="pen on paper")
    if hit.any():
        top.scatter(tool[hit, 0], tool[hit, 1], color=COLLISION_COLOR, s=6, zorder=3, label="too near something")
    if log is not None:
        top.plot(log[:, 0], log[:, 1], color=EXECUTED_COLOR, lw=0.8, label="executed")
    size = checked.scene.cube_size_mm
    for name, spot in checked.scene.spots.items():
        x, y = spot.position_mm[:2]
        n = checked.final_stacks.get(name, 0)
        top.add_patch(plt.Rectangle((x - size / 2, y - size / 2), size, size, fill=n > 0, alpha=0.5 if n else 1,
                                    ec="#aa6600", fc="#ffbb55"))
        top.annotate(f"{name} ({n})", (x, y + size * 0.7), ha="center", fontsize=7)
    plate = checked.scene.plate
    if plate is not None:
        top.add_patch(plt.Circle(plate.center_mm[:2], plate.radius_mm, fill=False, ec="#556b2f", ls="--"))
    if checked.scene.pen_holder_mm is not None:
        hx, hy = checked.scene.pen_holder_mm[:2]
        top.plot([hx], [hy], "s", color="#444444", label="pen holder")
    top.plot([0], [0], "k+", ms=12, label="robot base")
    top.set_aspect("equal")
    top.set_xlim(-50, 350)
    top.set_ylim(-200, 200)
    top.set_xlabel("x (mm)")
    top.set_ylabel("y (mm)")
    top.set_title("seen from above: drawing, spots (cubes at the end)", fontsize=9)
    top.grid(alpha=0.3)
    top.legend(loc="lower right", fontsize=7)

    # (c) joint angles against time with each joint's limits shaded
    lim_deg = np.degrees(robot.joint_limits_rad)
    colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd"]
    for j in range(4):
        jt.plot(s.t_s, np.degrees(q[:, j]), color=colors[j], lw=1, label=f"j{j + 1} {robot.profile.joints[j].name}")
        jt.axhspan(lim_deg[j, 1], 200, color=colors[j], alpha=0.06)
        jt.axhspan(-200, lim_deg[j, 0], color=colors[j], alpha=0.06)
    jt.set_ylim(-190, 190)
    jt.set_xlabel("time (s)")
    jt.set_ylabel("joint angle (°)")
    jt.set_title("joints against time (limits shaded)", fontsize=9)
    jt.grid(alpha=0.3)
    jt.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    return fig, {"arm": ax3, "top": top, "joints": jt}


def executed_tool_path(robot, log_path: str, dry=None,
                       digest: str | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """From a run log: the tool positions (K, 3) mm of the positions read back while the program
    ran, those positions (K, 5) ticks, the timeline row each was read at (K,), and when, in
    control periods into the timeline (K,; NaN in a log from before armscript logged it: the
    caller takes the row's own time). The approach to the first pose (logged at row -1) is left
    out: it has no plan to be drawn over. ``digest``: the program's motion digest; a log of
    another motion (its ``meta_json`` says which) is bad usage. With the program's ``dry`` run and a profile with
    backlash, the tool is where the links were: the reads (the motors) less the plan's lead over
    the play at their moment (``backlash.offsets_ticks``), as the plan it is drawn over is the
    links'."""
    from armscript.robot.errors import UsageError

    try:
        with np.load(log_path) as z:
            read, rows = np.asarray(z["read"]).reshape(-1, 5), np.asarray(z["read_row"]).reshape(-1)
            pos = np.asarray(z["read_pos"], dtype=float).reshape(-1) if "read_pos" in z.files else np.full(len(rows), np.nan)
            meta = json.loads(bytes(z["meta_json"]).decode()) if "meta_json" in z.files else {}
    except FileNotFoundError:
        raise UsageError(f"{log_path}: no such file", help="make one with `arm run ... --log RUN.npz`") from None
    except (OSError, KeyError, ValueError, TypeError, EOFError) as exc:
        raise UsageError(f"{log_path}: not a run log ({type(exc).__name__})",
                         help="make one with `arm run ... --log RUN.npz`") from None
    ran = meta.get("motion_digest") if isinstance(meta, dict) else None  # (logs before it: not checked)
    if digest is not None and ran and ran != digest:
        raise UsageError(f"{log_path}: the log is of another motion than this program's (a run of "
                         f"{meta.get('program') or 'another program'}, or of this one before it changed)",
                         help="give the log of a run of this program as it is now, or run it again with --log")
    from armscript.robot.runtime import APPROACH_ROW

    if len(pos) != len(rows):
        raise UsageError(f"{log_path}: not a run log (read_pos and read_row differ in length)",
                         help="make one with `arm run ... --log RUN.npz`")
    program = rows != APPROACH_ROW
    read, rows, pos = read[program], rows[program], pos[program]
    links = read[:, :4].astype(float)
    if dry is not None and any(robot.profile.servo.backlash_rad) and len(rows):
        from armscript.robot import backlash
        from armscript.robot.runtime import rows_at

        s = dry.samples
        times = np.rint(np.asarray(s.t_s) / robot.profile.control_period_s)
        at = np.where(np.isnan(pos), times[np.clip(rows, 0, len(times) - 1)], pos)
        links -= rows_at(backlash.offsets_ticks(robot, s.q, s.t_s), times, at)
    return robot.fk(robot.ticks_to_joints(links, check=False))[0], read, rows, pos


def log_deviation_mm(robot, dry, read, rows, pos) -> np.ndarray:
    """The deviation (K,) mm of each read of a run log from the dry run's plan at its moment
    (``runtime.tool_deviation_mm``), against the ticks the timeline has (``DryRun.joint_ticks``),
    as the run's summary measures it; a read without its moment is taken at its row's time."""
    from armscript.robot.runtime import tool_deviation_mm

    planned = dry.joint_ticks(robot)
    times = np.rint(np.asarray(dry.samples.t_s) / robot.profile.control_period_s)
    pos = np.where(np.isnan(pos), times[np.clip(rows, 0, len(times) - 1)], pos)
    return tool_deviation_mm(robot, read[:, :4], pos, planned, times)


MAX_FRAMES = 1200  # the most frames a GIF gets


def _streaming_gif_writer(fps: float):
    """A matplotlib movie writer that writes each GIF frame to the file as it is drawn (Pillow's
    ``getheader``/``getdata``), in the first frame's palette: memory stays one frame, whatever
    the number of frames (matplotlib's PillowWriter keeps every frame until the end)."""
    from matplotlib.animation import AbstractMovieWriter
    from PIL import GifImagePlugin, Image

    class StreamingGifWriter(AbstractMovieWriter):
        def setup(self, fig, outfile, dpi=None):
            super().setup(fig, outfile, dpi=dpi)
            self._file = open(outfile, "wb")
            self._palette = None

        def grab_frame(self, **savefig_kwargs):
            buf = self.fig.canvas
            buf.draw()
            rgb = Image.frombuffer("RGBA", buf.get_width_height(), buf.buffer_rgba(), "raw", "RGBA", 0, 1).convert("RGB")
            offset = (0, 0)
            if self._palette is None:
                self._palette = rgb.quantize(colors=255, dither=Image.Dither.NONE)
                frame = self._palette
                for chunk in GifImagePlugin.getheader(frame, info={"loop": 0, "duration": 1000 / self.fps})[0]:
                    self._file.write(chunk)
                self._last = np.asarray(frame)
            else:
                frame = rgb.quantize(palette=self._palette, dither=Image.Dither.NONE)
                now = np.asarray(frame)
                changed = np.argwhere(now != self._last)  # only what changed is written (over the last frame)
                y0, x0 = changed.min(axis=0) if len(changed) else (0, 0)
                y1, x1 = changed.max(axis=0) + 1 if len(changed) else (1, 1)
                self._last = now
                frame, offset = frame.crop((int(x0), int(y0), int(x1), int(y1))), (int(x0), int(y0))
            for chunk in GifImagePlugin.getdata(frame, offset=offset, duration=int(round(1000 / self.fps)), disposal=1):
                self._file.write(chunk)

        def finish(self):
            self._file.write(b";")  # the GIF trailer
            self._file.close()

    return StreamingGifWriter(fps=fps)


def animate_program(checked, dry, path: str, fps: float = 10.0, title: str = "", every_s: float | None = None,
                    progress=None) -> int:
    """Write a GIF of the arm moving through the program, a frame every ``every_s`` s of program
    time (default 1 / ``fps``: real time), played at ``fps``; returns the number of frames.
    ``progress(done, total)`` is called as frames are written."""
    plt = _mpl()
    from matplotlib.animation import FuncAnimation

    robot = checked.robot
    s = dry.samples
    q = np.nan_to_num(s.q)
    # a frame every 1/fps s of program time (a compact hold's row is shown for the hold's length)
    # (at most MAX_FRAMES: a longer program is shown faster than real time)
    end = float(s.t_s[-1]) if len(s) else 0.0
    step = every_s if every_s else 1.0 / fps
    frame_t = np.linspace(0.0, end, min(MAX_FRAMES, int(end / step + 1e-9) + 1))
    rows = np.maximum(np.searchsorted(s.t_s, frame_t + 1e-9, side="right") - 1, 0)
    tool = tool_tips_mm(robot, dry.plan, s)
    fig = plt.figure(figsize=(5, 4.5), dpi=80)
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    ax.set_xlim(-50, 300)
    ax.set_ylim(-175, 175)
    ax.set_zlim(0, 300)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.plot(tool[:, 0], tool[:, 1], tool[:, 2], color=PATH_COLOR, lw=0.6)
    (arm_line,) = ax.plot([], [], [], "-o", color="#333333", lw=2, ms=3)
    label = ax.set_title(title, fontsize=9)
    frames_all = robot.frames(q[rows])[:, :, :3, 3]

    def update(k):
        pts = frames_all[k]
        arm_line.set_data(pts[:, 0], pts[:, 1])
        arm_line.set_3d_properties(pts[:, 2])
        label.set_text(f"{title}  t = {frame_t[k]:.1f} s")
        return arm_line, label

    anim = FuncAnimation(fig, update, frames=len(rows), blit=False)
    anim.save(path, writer=_streaming_gif_writer(fps),
              progress_callback=(lambda i, n: progress(i + 1, n)) if progress is not None else None)
    plt.close(fig)
    return len(rows)


def reach_map(robot, z_mm: float, pitch_deg: float, elbow: str = "up", points=None, title: str = "",
              resolution_mm: float = 2.0, span_mm: float = 400.0):
    """The reachable region of the plane z at a pitch: a figure and the boolean grid."""
    plt = _mpl()
    xs = np.arange(-span_mm, span_mm + resolution_mm / 2, resolution_mm)
    ys = np.arange(-span_mm, span_mm + resolution_mm / 2, resolution_mm)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z_mm)], axis=1)
    ok = robot.feasible(pts, math.radians(pitch_deg), elbow == "up").reshape(gx.shape)
    fig, ax = plt.subplots(figsize=(6.5, 6), dpi=100)
    ax.imshow(ok, origin="lower", extent=(xs[0], xs[-1], ys[0], ys[-1]), cmap="Greens", alpha=0.6, vmin=0, vmax=1.6)
    ax.contour(gx, gy, ok.astype(float), levels=[0.5], colors="#2e7d32", linewidths=1)
    if points is not None and len(points):
        p = np.asarray(points)
        inside = robot.feasible(p, math.radians(pitch_deg), elbow == "up")
        ax.plot(p[inside, 0], p[inside, 1], ".", color=PEN_COLOR, ms=2, label="program points, reachable")
        if (~inside).any():
            ax.plot(p[~inside, 0], p[~inside, 1], ".", color=EXECUTED_COLOR, ms=3, label="program points, NOT reachable")
        ax.legend(loc="lower right", fontsize=8)
    ax.plot([0], [0], "k+", ms=12)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(title or f"reachable at z = {z_mm:g} mm, pitch {pitch_deg:g}°, elbow {elbow}", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig, ok


def motion_digest(checked, dry) -> str | None:
    """The motion digest of the timeline the program compiles to (what a run log of it records:
    ``Timeline.motion_digest``), or None for a program whose dry run failed (it has no timeline)."""
    if not dry.ok:
        return None
    from ..planning import timeline as tl

    return tl.compile_timeline(checked, dry).motion_digest()
