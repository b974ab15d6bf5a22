"""``arm view``: one self-contained HTML page of a plan, to turn around, scrub and play.

The page draws with plotly.js (the ``view`` extra: the ``plotly`` package carries it). It was
chosen because it is well kept, it comes from PyPI like everything else armscript needs (no npm
to install), and its 3-D scene has an orbiting camera, hover readouts and a legend already.
armscript draws only what moves. plotly.js is 4.8 MB, so the page carries it gzip-compressed
(1.9 MB as base64) and the browser unpacks it with its own ``DecompressionStream``. The page opens
with no network and stays under 5 MB for the example programs.

What the page holds (``page_data``): the program's lines, the scene's fixed objects, the tool
path split by kind (pen on paper, travel, carrying a cube, on the plate's knob), the spots, and
one frame every ``every_s`` of program time. A frame holds the arm's parts (the collision
model's capsules, or the kinematic chain), the objects standing at that moment (the cubes on
their spots, the one in the gripper, the knob where the plate has turned it), the source line
and kind of the segment, and, with a run log, the executed tool point and its deviation from the
plan. All lengths are mm, rounded to 0.1 mm.
"""

from __future__ import annotations

import base64
import gzip
import json
import math
from importlib import resources

import numpy as np

from armscript.robot import collision as col

from ..planning import collisions as C
from ..planning.sampler import sample_pens_mm, tool_tips_mm

DEFAULT_EVERY_S = 0.05  # a frame every 50 ms of program time (20 per second of it)
MAX_FRAMES = 4000  # a longer program gets frames further apart
MAX_PATH_POINTS = 40_000  # the drawn tool path is thinned to about this many points
KINDS = ("pen", "travel", "carry", "knob")
KIND_WORDS = {"pen": "pen on paper", "travel": "travel", "carry": "carrying a cube", "knob": "turning the plate"}


def _r(a) -> list:
    """Numbers rounded to 0.1 mm, as a JSON-ready list (NaN as None)."""
    a = np.round(np.asarray(a, dtype=float), 1)
    return [None if not math.isfinite(v) else (int(v) if v == int(v) else v) for v in a.ravel().tolist()]


def sample_kinds(checked, dry, tool=None) -> np.ndarray:
    """Per sample, an index into ``KINDS``: what the tool is doing (``tool``: the samples' tool
    points (N, 3) mm, if already known)."""
    from .plotting import pen_down_mask

    s = dry.samples
    segs = dry.plan.segments
    carrying = np.array([seg.carried_mm > 0 for seg in segs] + [False])[s.segment]
    knob = np.array([("knob",) in seg.touching for seg in segs] + [False])[s.segment]
    kind = np.full(len(s), KINDS.index("travel"))
    kind[carrying] = KINDS.index("carry")
    kind[knob] = KINDS.index("knob")
    kind[pen_down_mask(checked, dry, tool)] = KINDS.index("pen")
    return kind


def _paths(tool: np.ndarray, kinds: np.ndarray) -> dict:
    """The tool path per kind, as x, y, z lists broken (None) between runs of that kind, thinned
    to about ``MAX_PATH_POINTS`` (both ends of every run kept)."""
    if len(tool) == 0:
        return {}
    run = np.concatenate([[0], np.cumsum(np.diff(kinds) != 0)])  # which run of one kind each sample is in
    step = max(1, int(math.ceil(len(tool) / MAX_PATH_POINTS)))
    keep = np.zeros(len(tool), dtype=bool)
    keep[::step] = True
    first = np.concatenate([[True], run[1:] != run[:-1]])
    keep |= first | np.concatenate([first[1:], [True]])
    out = {}
    for k, name in enumerate(KINDS):
        idx = np.flatnonzero(keep & (kinds == k))
        if idx.size == 0:
            continue
        pts = tool[idx]
        breaks = np.flatnonzero(run[idx[1:]] != run[idx[:-1]]) + 1
        pts = np.insert(pts, breaks, np.nan, axis=0)
        out[name] = {"x": _r(pts[:, 0]), "y": _r(pts[:, 1]), "z": _r(pts[:, 2])}
    return out


def _shape(obj) -> tuple[str, list]:
    s = obj.shape
    if isinstance(s, col.Box):
        return "box", _r(list(s.center_mm) + list(s.half_mm)) + [round(float(s.yaw_rad), 4)]
    return "cylinder", _r([s.center_xy_mm[0], s.center_xy_mm[1], s.radius_mm, s.z_mm[0], s.z_mm[1]])


def _objects(objs) -> dict:
    out = {"box": [], "cylinder": []}
    for o in objs:
        kind, values = _shape(o)
        out[kind].append(values)
    return out


def page_data(checked, dry, title: str, every_s: float | None = None, log=None, failing=None) -> dict:
    """Everything the page shows (module doc). ``log``: (executed tool points (K, 3) mm, their
    timeline rows (K,), their deviations (K,) mm) or None; ``failing``: (line, message) or None."""
    robot = checked.robot
    scene = checked.scene
    s = dry.samples
    segs = dry.plan.segments
    q = np.nan_to_num(s.q)
    tool = tool_tips_mm(robot, dry.plan, s)
    kinds = sample_kinds(checked, dry, tool)
    end = float(s.t_s[-1]) if len(s) else 0.0
    step = max(every_s or DEFAULT_EVERY_S, end / (MAX_FRAMES - 1) if end > 0 else 0.0)
    frame_t = np.arange(0.0, end, step) if end > 0 else np.zeros(1)
    if end > 0:
        frame_t = np.append(frame_t, end)  # the last frame is the program's end
    rows = np.maximum(np.searchsorted(s.t_s, frame_t + 1e-9, side="right") - 1, 0)
    frames = robot.frames(q[rows])
    model = robot.profile.collision
    if model is not None:
        a, b, radius = col.link_points(list(model.links), frames, s.gripper_mm[rows])
        link_names = [C.PART_WORDS.get(link.name, link.name) for link in model.links]
        pens = sample_pens_mm(dry.plan, s)[rows]
        if (pens > 0).any():  # the held pen beyond the fingers, as the collision check has it
            a, b, radius = _with_pen(a, b, radius, frames, pens)
            link_names.append("held pen")
    else:  # no collision model: the kinematic chain, frame to frame
        pts = frames[:, :, :3, 3]
        a, b = pts[:, :-1], pts[:, 1:]
        radius = np.full(a.shape[1], 10.0)
        link_names = ["base", "upper arm", "forearm", "gripper"]
    seg_of = s.segment[rows]
    moved = _moved_cubes(segs, s, tool)
    # the worlds the frames pass through: the cubes on the spots and the knob where the plate is
    worlds, world_index, world_of_frame = [], {}, []
    for k, si in enumerate(seg_of):
        seg = segs[si] if si >= 0 else None
        stacks = seg.stacks if seg is not None else scene.initial_stacks
        angle = seg.plate_angle_rad if seg is not None else 0.0
        turns = seg.spot_turns if seg is not None else {}  # the cubes the plate took round with it
        gone, put = moved[si] if si >= 0 else (frozenset(), None)
        key = (tuple(sorted(stacks.items())), angle, tuple(sorted(turns.items())), gone, put)
        if key not in world_index:
            objs = [o for o in C.scene_objects(scene, dict(stacks), [angle], {n: {t} for n, t in turns.items()})
                    if (o.key[0] == "cube" and o.key not in gone and o.turn_rad == turns.get(o.key[1], 0.0))
                    or (o.key[0] == "knob" and o.key[1] == angle)]
            world = _objects(objs)
            if put is not None:
                world["box"].append(list(put))
            world_index[key] = len(worlds)
            worlds.append(world)
        world_of_frame.append(world_index[key])
    carried = np.array([seg.carried_mm for seg in segs] + [0.0])[seg_of]
    yaw = np.arctan2(tool[rows, 1], tool[rows, 0]) if len(s) else np.zeros(len(rows))
    lines = [segs[si].span.line if si >= 0 else 0 for si in seg_of]
    labels = [segs[si].label if si >= 0 else "start" for si in seg_of]
    static = [o for o in C.scene_objects(scene, {}, []) if o.key[0] in ("holder", "plate")]
    paper = C.paper_object(checked)
    data = {
        "title": title,
        "program": checked.source.text.splitlines() if checked.source is not None else [],
        "duration_s": round(end, 3),
        "period_s": robot.profile.control_period_s,
        "kinds": [KIND_WORDS[k] for k in KINDS],
        "links": [{"name": n, "radius_mm": round(float(r), 1)} for n, r in zip(link_names, radius)],
        "frames": {
            "t": [round(float(t), 3) for t in frame_t],
            "row": rows.tolist(),
            "line": lines,
            "label": labels,
            "kind": [KIND_WORDS[KINDS[k]] for k in kinds[rows]],
            "gripper_mm": _r(s.gripper_mm[rows]),
            "world": world_of_frame,
            "a": _r(a), "b": _r(b),  # (frames, links, 3) flattened: where each part starts and ends
            "tool": _r(tool[rows]),
            "joints": _r(frames[:, :, :3, 3]),  # (frames, 5, 3): base, shoulder, elbow, wrist, tool
            "carried_mm": _r(carried),
            "yaw": [round(float(v), 4) for v in yaw],
        },
        "worlds": worlds,
        "static": _objects(static + ([paper] if paper is not None else [])),
        "paths": _paths(tool, kinds),
        "spots": [{"name": n, "at": _r(sp.position_mm)} for n, sp in scene.spots.items()],
        "bounds": _bounds(tool, scene),
        "executed": None,
        "deviation_mm": None,
        "failing": None if failing is None else {"line": failing[0], "message": failing[1]},
    }
    if log is not None:
        points, read_rows, deviation = log
        data["executed"] = {"x": _r(points[:, 0]), "y": _r(points[:, 1]), "z": _r(points[:, 2])}
        # per frame, the last read at or before the frame's row: its point and deviation
        order = np.argsort(read_rows, kind="stable")
        at = np.searchsorted(read_rows[order], rows, side="right") - 1
        have = at >= 0
        pick = order[np.maximum(at, 0)]
        data["deviation_mm"] = [round(float(deviation[p]), 2) if h else None for p, h in zip(pick, have)]
        data["frames"]["executed"] = [_r(points[p]) if h else None for p, h in zip(pick, have)]
    return data


def _with_pen(a, b, radius, frames, pens_mm):
    """The parts' ends ``a``, ``b`` (F, L, 3) mm and radii (L,) with the held pen's capsule
    (``collisions.pen_capsule``) as one more part: where a frame holds no pen (``pens_mm`` (F,)
    0) its ends are NaN, and the page draws nothing there."""
    held = pens_mm > 0
    ends = np.full((2, len(pens_mm), 1, 3), np.nan)
    start, end, pen_radius = C.pen_capsule(frames[held], pens_mm[held])
    ends[0, held, 0], ends[1, held, 0] = start, end
    return (np.concatenate([a, ends[0]], axis=1), np.concatenate([b, ends[1]], axis=1),
            np.append(radius, pen_radius))


def _moved_cubes(segs, s, tool) -> list:
    """Per segment, (the cubes it has lifted off their spots, the box of one it has put down) as
    the page shows them. A segment's ``stacks`` are the world before its command: while a command
    carries a cube, that cube is in the gripper, not on its spot; once it lets go, the cube stays
    where the gripper put it (a box: centre, half sizes, yaw), until the next command's world
    has it on its new spot."""
    out, op, gone, put = [], None, frozenset(), None
    for i, seg in enumerate(segs):
        if seg.op_index != op:
            op, gone, put = seg.op_index, frozenset(), None
        if seg.carried_mm > 0:
            gone = gone | {k for k in seg.touching if k[0] == "cube"}
            put = None
            last = int(np.searchsorted(s.segment, i, side="right")) - 1  # segments run in order
            if last >= 0 and s.segment[last] == i:
                x, y, z = (float(v) for v in tool[last])
                half = seg.carried_mm / 2
                last = (round(x, 1), round(y, 1), round(z, 1), half, half, half, round(math.atan2(y, x), 4))
        elif gone and put is None and i > 0 and segs[i - 1].carried_mm > 0 and segs[i - 1].op_index == op:
            put = last
        out.append((gone, put))
    return out


def _bounds(tool: np.ndarray, scene) -> list:
    """[[x lo, x hi], [y lo, y hi], [z lo, z hi]] mm: the robot's base, the path and the scene, with room."""
    pts = [np.zeros((1, 3)), tool.reshape(-1, 3)]
    for spot in scene.spots.values():
        pts.append(np.asarray(spot.position_mm, dtype=float)[None, :])
    if scene.pen_holder_mm is not None:
        pts.append(np.asarray(scene.pen_holder_mm, dtype=float)[None, :])
    if scene.plate is not None:
        c, r = scene.plate.center_mm, scene.plate.radius_mm
        pts.append(np.array([[c[0] - r, c[1] - r, 0], [c[0] + r, c[1] + r, c[2]]], dtype=float))
    allp = np.concatenate(pts)
    allp = allp[np.isfinite(allp).all(axis=1)]
    lo, hi = allp.min(axis=0) - 60.0, allp.max(axis=0) + 60.0
    lo[2], hi[2] = 0.0, max(hi[2], 150.0)
    return [[round(float(lo[i]), 1), round(float(hi[i]), 1)] for i in range(3)]


def plotly_js_gzip_b64() -> str:
    """plotly.js, gzip-compressed and base64-encoded (the page unpacks it)."""
    from plotly.offline import get_plotlyjs

    return base64.b64encode(gzip.compress(get_plotlyjs().encode("utf-8"), 9, mtime=0)).decode("ascii")


def render_page(data: dict) -> str:
    """The HTML page: the template with the data and plotly.js in it."""
    template = (resources.files("armscript.interpreter.views") / "view.html").read_text(encoding="utf-8")
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    title = (data.get("title") or "armscript").replace("&", "&amp;").replace("<", "&lt;")
    return (template.replace("{{TITLE}}", title)
            .replace("{{PLOTLY_GZIP_B64}}", plotly_js_gzip_b64())
            .replace("{{DATA}}", payload))
