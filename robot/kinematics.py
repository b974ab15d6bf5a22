"""Forward and analytic inverse kinematics of a 4-DOF arm (base yaw + three pitch joints).

Pure numpy functions on arrays; ``Robot`` in ``model.py`` is the thin object over them.

Array layouts (documented once, used everywhere):
- joint angles ``q``: (N, 4) radians, columns are joints 1-4; ROBOTIS's convention: joint 1 about
  +z, joints 2-4 about +y, so a positive angle tilts the arm down;
- targets: (N, 3) millimetres in the robot frame (origin on the base axis at the mounting surface,
  x forward, z up);
- pitch: (N,) radians, the tool's x axis against the horizontal: 0 horizontal, -pi/2 straight down;
- frames: (N, 5, 4, 4) homogeneous transforms of base, shoulder, elbow, wrist and tool.

The inverse is the report's closed form (its section 1.1 and appendix 1.4): the base angle from
atan2(y, x), the wrist point from the chosen pitch, the law of cosines for the elbow with elbow up
or down, the last joint from the pitch. It works in the arm's vertical plane with the elevation
angles of the report's DH model: ``theta1 = alpha0 - q2``, ``theta2 = -alpha0 - q3``,
``theta3 = -q4`` where ``alpha0`` is the upper arm's elevation at q2 = 0 (docs/kinematics.md).
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .profile import RobotProfile

FRAME_NAMES = ("base", "shoulder", "elbow", "wrist", "tool")


class IKStatus(IntEnum):
    """Why a target has (or has no) solution. ``excess`` says by how much, in the unit named."""

    OK = 0
    BEYOND_REACH = 1  # excess: mm beyond the farthest the wrist can be
    TOO_CLOSE = 2  # excess: mm nearer than the wrist can fold
    JOINT_LIMIT = 3  # excess: radians past the limit of ``limit_joint``
    NOT_FINITE = 4  # a NaN or infinite coordinate or pitch


@dataclass(frozen=True)
class ArmGeometry:
    """The planar parameters the closed form needs, derived from a profile. Lengths in mm."""

    shoulder_r_mm: float  # shoulder joint's distance from the base axis
    shoulder_z_mm: float  # shoulder joint's height above the origin
    upper_x_mm: float  # upper arm vector at q2 = 0, in the shoulder frame
    upper_z_mm: float
    forearm_mm: float
    tool_mm: float
    limits_rad: np.ndarray  # (4, 2)

    @property
    def upper_mm(self) -> float:
        return float(np.hypot(self.upper_x_mm, self.upper_z_mm))

    @property
    def alpha0_rad(self) -> float:
        """Elevation of the upper arm at q2 = 0 (79.38 deg on the OpenManipulator-X)."""
        return float(np.arctan2(self.upper_z_mm, self.upper_x_mm))

    @classmethod
    def from_profile(cls, profile: RobotProfile, limits_rad: np.ndarray | None = None) -> "ArmGeometry":
        """The geometry of a profile; ``limits_rad`` (4, 2) overrides its joint limits."""
        j = profile.joints
        return cls(
            shoulder_r_mm=j[0].origin_mm[0] + j[1].origin_mm[0],
            shoulder_z_mm=j[0].origin_mm[2] + j[1].origin_mm[2],
            upper_x_mm=j[2].origin_mm[0],
            upper_z_mm=j[2].origin_mm[2],
            forearm_mm=j[3].origin_mm[0],
            tool_mm=profile.tool_mm[0],
            limits_rad=profile.joint_limits_rad if limits_rad is None else np.asarray(limits_rad, float),
        )


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap radians into (-pi, pi]."""
    w = np.mod(a + np.pi, 2 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def _planar_chain(geo: ArmGeometry, q: np.ndarray):
    """Positions (r, z) of shoulder, elbow, wrist, tool and the cumulative pitch sums, each (N,)."""
    q2, q3, q4 = q[:, 1], q[:, 2], q[:, 3]
    s2, s3, s4 = q2, q2 + q3, q2 + q3 + q4
    r1, z1 = np.full_like(q2, geo.shoulder_r_mm), np.full_like(q2, geo.shoulder_z_mm)
    # A vector (x, z) in a frame pitched by s maps to (x cos s + z sin s, -x sin s + z cos s).
    c2, n2 = np.cos(s2), np.sin(s2)
    r2 = r1 + geo.upper_x_mm * c2 + geo.upper_z_mm * n2
    z2 = z1 - geo.upper_x_mm * n2 + geo.upper_z_mm * c2
    r3 = r2 + geo.forearm_mm * np.cos(s3)
    z3 = z2 - geo.forearm_mm * np.sin(s3)
    r4 = r3 + geo.tool_mm * np.cos(s4)
    z4 = z3 - geo.tool_mm * np.sin(s4)
    return (r1, z1, r2, z2, r3, z3, r4, z4), (s2, s3, s4)


def forward(geo: ArmGeometry, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool point (N, 3) mm and pitch (N,) rad for joint angles q (N, 4) rad."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    (_, _, _, _, _, _, r4, z4), (_, _, s4) = _planar_chain(geo, q)
    c1, n1 = np.cos(q[:, 0]), np.sin(q[:, 0])
    return np.stack([r4 * c1, r4 * n1, z4], axis=1), wrap_angle(-s4)


def tool_jacobian(geo: ArmGeometry, q: np.ndarray):
    """Tool point (N, 3) mm, pitch (N,) rad, and their derivatives by each joint: (N, 4, 3) mm/rad
    and (4,) rad/rad (the same in every pose: the pitch is -(q2 + q3 + q4)), for joint angles q
    (N, 4) rad. Closed form: the base turns the point about z; a pitch joint turns the rest of the
    chain about its own axis in the arm's plane."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    (_, _, r2, z2, r3, z3, r4, z4), (_, _, s4) = _planar_chain(geo, q)
    r1, z1 = geo.shoulder_r_mm, geo.shoulder_z_mm
    c1, n1 = np.cos(q[:, 0]), np.sin(q[:, 0])
    jac = np.zeros((len(q), 4, 3))
    jac[:, 0, 0], jac[:, 0, 1] = -r4 * n1, r4 * c1
    for j, (rj, zj) in enumerate(((r1, z1), (r2, z2), (r3, z3)), start=1):
        dr, dz = z4 - zj, -(r4 - rj)  # d(r, z)/ds of the chain beyond joint j (see _planar_chain)
        jac[:, j, 0], jac[:, j, 1], jac[:, j, 2] = dr * c1, dr * n1, dz
    dpitch = np.array([0.0, -1.0, -1.0, -1.0])  # pitch = -(q2 + q3 + q4)
    return np.stack([r4 * c1, r4 * n1, z4], axis=1), wrap_angle(-s4), jac, dpitch


def frame_heights(geo: ArmGeometry, q: np.ndarray, base_z_mm: float = 0.0) -> np.ndarray:
    """Heights z (N, 5) mm of base, shoulder, elbow, wrist and tool: the table check needs no more."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    (_, z1, _, z2, _, z3, _, z4), _ = _planar_chain(geo, q)
    return np.stack([np.full_like(z1, base_z_mm), z1, z2, z3, z4], axis=1)


def forward_frames(geo: ArmGeometry, q: np.ndarray, base_z_mm: float = 0.0) -> np.ndarray:
    """Every frame (N, 5, 4, 4): base, shoulder, elbow, wrist, tool, for q (N, 4) rad.

    ``base_z_mm`` is the height of the base joint's own frame (the first joint's origin).
    Each frame's rotation is Rz(q1) Ry(s) with s the sum of the pitch joints before it.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    n = q.shape[0]
    (r1, z1, r2, z2, r3, z3, r4, z4), (s2, s3, s4) = _planar_chain(geo, q)
    c1, n1 = np.cos(q[:, 0]), np.sin(q[:, 0])
    rs = np.stack([np.zeros(n), r1, r2, r3, r4], axis=1)  # (N, 5)
    zs = np.stack([np.full(n, base_z_mm), z1, z2, z3, z4], axis=1)
    ss = np.stack([np.zeros(n), s2, s3, s4, s4], axis=1)
    cs, ns = np.cos(ss), np.sin(ss)
    c1b, n1b = c1[:, None], n1[:, None]
    frames = np.zeros((n, 5, 4, 4))
    # Rz(q1) @ Ry(s) = [[c1 cs, -n1, c1 ns], [n1 cs, c1, n1 ns], [-ns, 0, cs]]
    frames[:, :, 0, 0] = c1b * cs
    frames[:, :, 0, 1] = -n1b
    frames[:, :, 0, 2] = c1b * ns
    frames[:, :, 1, 0] = n1b * cs
    frames[:, :, 1, 1] = c1b
    frames[:, :, 1, 2] = n1b * ns
    frames[:, :, 2, 0] = -ns
    frames[:, :, 2, 2] = cs
    frames[:, :, 0, 3] = rs * c1b
    frames[:, :, 1, 3] = rs * n1b
    frames[:, :, 2, 3] = zs
    frames[:, :, 3, 3] = 1.0
    return frames


@dataclass(frozen=True)
class IKRaw:
    """The closed form's answer for N targets. ``q`` rows are NaN where ``status`` is not OK."""

    q: np.ndarray  # (N, 4) rad
    status: np.ndarray  # (N,) IKStatus values
    excess: np.ndarray  # (N,) mm or rad, see IKStatus
    limit_joint: np.ndarray  # (N,) joint index 0-3 for JOINT_LIMIT, else -1


def inverse(
    geo: ArmGeometry,
    targets_mm: np.ndarray,
    pitch: np.ndarray | float,
    elbow_up: np.ndarray | bool = True,
    base_hint_rad: np.ndarray | float = 0.0,
    pitch_unit_rad: float = 1.0,
) -> IKRaw:
    """Solve joint angles for targets (N, 3) mm at pitch (scalar or (N,)), in radians unless
    ``pitch_unit_rad`` says otherwise (``math.pi / 180`` for degrees, converted chunk by chunk).

    ``elbow_up`` picks the branch (scalar or (N,) bool). ``base_hint_rad`` is the base angle used
    for targets on the base axis, where atan2(y, x) is undefined. Arrays broadcast against each
    other, so targets (N, 1, 3) with pitch (1, M) solve an N x M grid. Joint angles are wrapped
    into [-pi, pi]. A small solve (``REMEMBERED_ROWS`` targets or fewer) asked again with the same
    inputs is answered from the last ones (``_SOLVED``): a planner asks the same path again for a
    repeat's runs, for each help it tries, and an editor for every check of a program.
    """
    t = np.asarray(targets_mm, dtype=float)
    phi = np.asarray(pitch, dtype=float)
    if phi.ndim == 0:
        phi, pitch_unit_rad = phi * pitch_unit_rad, 1.0
    up = np.asarray(elbow_up, dtype=bool)
    hint = np.asarray(base_hint_rad, dtype=float)
    if t.size > 3 * REMEMBERED_ROWS:
        return _inverse(geo, t, phi, up, hint, pitch_unit_rad)
    key = (id(geo), pitch_unit_rad, t.shape, phi.shape, up.shape, hint.shape, t.tobytes(), phi.tobytes(),
           up.tobytes(), hint.tobytes())
    found = _SOLVED.get(geo, key)
    if found is None:
        found = _SOLVED.put(geo, key, _inverse(geo, t, phi, up, hint, pitch_unit_rad))
    return found


REMEMBERED_ROWS = 256  # a solve of at most this many targets is remembered
REMEMBERED_SOLVES = 1024  # the last this many: 5 MB for the planner's 64-point paths, 20 MB at the most


class _Solved:
    """The last small solves by their inputs (bytes, shapes and the geometry's identity), least
    recently used first out. Answers are copies: a caller may write into what it is given. Shared
    by threads (a lock)."""

    def __init__(self, most: int):
        self.most = most
        self.entries: OrderedDict = OrderedDict()
        self.lock = threading.Lock()

    def get(self, geo: ArmGeometry, key: tuple) -> IKRaw | None:
        with self.lock:
            hit = self.entries.get(key)
            if hit is None or hit[0] is not geo:  # (the geometry is held, so its id is not reused)
                return None
            self.entries.move_to_end(key)
        return _copied(hit[1])

    def put(self, geo: ArmGeometry, key: tuple, raw: IKRaw) -> IKRaw:
        with self.lock:
            self.entries[key] = (geo, _copied(raw))
            self.entries.move_to_end(key)
            while len(self.entries) > self.most:
                self.entries.popitem(last=False)
        return raw

    def clear(self) -> None:
        with self.lock:
            self.entries.clear()


def _copied(raw: IKRaw) -> IKRaw:
    return IKRaw(raw.q.copy(), raw.status.copy(), raw.excess.copy(), raw.limit_joint.copy())


_SOLVED = _Solved(REMEMBERED_SOLVES)


def _inverse(geo: ArmGeometry, t: np.ndarray, phi: np.ndarray, up: np.ndarray, hint: np.ndarray,
             pitch_unit_rad: float) -> IKRaw:
    """``inverse`` of arrays already made (``phi`` a scalar in rad, or in ``pitch_unit_rad``)."""
    if t.ndim == 2 and up.ndim <= 1 and hint.ndim <= 1 and all(
            v.ndim == 0 or v.shape == t.shape[:1] for v in (phi, up, hint)):
        shape = t.shape[:1]  # a list of targets, each with its own (or one shared) pitch: no broadcasting
        x, y, z = t[:, 0], t[:, 1], t[:, 2]
    else:
        shape = np.broadcast_shapes(t.shape[:-1], phi.shape, up.shape, hint.shape)
        x, y, z = (np.broadcast_to(t[..., k], shape).reshape(-1) for k in range(3))  # views when 1-D
        # Scalars stay scalars: one tan for a whole motion at a fixed pitch.
        phi = phi if phi.ndim == 0 else np.broadcast_to(phi, shape).reshape(-1)
        up = up if up.ndim == 0 else np.broadcast_to(up, shape).reshape(-1)
        hint = hint if hint.ndim == 0 else np.broadcast_to(hint, shape).reshape(-1)
    n = int(np.prod(shape))
    q_t = np.empty((4, n))  # joint-major inside: every write below is contiguous
    ok = np.empty(n, dtype=bool)
    kernel = _kernel(geo, min(n, _CHUNK), pitch_unit_rad)
    # Chunks keep every temporary in cache, in buffers reused from chunk to chunk.
    for a in range(0, n, _CHUNK):
        b = min(a + _CHUNK, n)
        kernel.solve(x[a:b], y[a:b], z[a:b], _part(phi, a, b), _part(up, a, b), _part(hint, a, b),
                     q_t[:, a:b], ok[a:b])
    q = q_t.T  # (n, 4), column-major
    status, excess, limit_joint = _classify(geo, q, ok, x, y, z, phi, pitch_unit_rad)
    return IKRaw(q=q.reshape(shape + (4,)), status=status.reshape(shape), excess=excess.reshape(shape),
                 limit_joint=limit_joint.reshape(shape))


_CHUNK = 16384
_TWO_PI = 2 * np.pi
_COS_TOLERANCE = 1e-12  # a wrist this far (as cos of the elbow angle) past full reach still counts


_KERNELS = threading.local()  # per thread: the last kernel made for each (geometry, pitch unit)
_SMALL_KERNEL = 256  # a kernel is made at least this large, so that small solves share one


def _kernel(geo: "ArmGeometry", size: int, pitch_unit_rad: float) -> "_Kernel":
    """A ``_Kernel`` for ``geo`` with buffers for ``size`` rows: the thread's last one for the same
    geometry and pitch unit when it is large enough (a planner solves hundreds of short paths, and
    making the kernel was a sixth of each solve), else a new one, kept."""
    cache = getattr(_KERNELS, "by_key", None)
    if cache is None:
        cache = _KERNELS.by_key = {}
    key = (id(geo), pitch_unit_rad)
    kernel = cache.get(key)
    if kernel is None or kernel.geo is not geo or kernel.size < size:
        kernel = _Kernel(geo, max(size, _SMALL_KERNEL), pitch_unit_rad)
        if len(cache) > 8:  # geometries come and go (calibrations, tests): keep a few
            cache.clear()
        cache[key] = kernel
    return kernel


def _part(v: np.ndarray, a: int, b: int):
    return v if v.ndim == 0 else v[a:b]


class _Kernel:
    """The closed form as a fixed sequence of in-place ufunc calls on one chunk.

    Work buffers of one chunk's size are made once and reused, so every temporary stays in cache.
    The wrist W (relative to the shoulder, in the arm's plane) comes from the pitch by the half-angle
    tangent, which numpy evaluates an order of magnitude faster than cos and sin: with u = tan(phi/2),
    cos phi = 2/(1+u^2) - 1 and sin phi = u 2/(1+u^2). With D^2 = |W|^2 the elbow triangle gives

        c = D^2 - l1^2 - l2^2 = 2 l1 l2 cos(beta)          (law of cosines; beta is the elbow's bend)
        h = sqrt((2 l1 l2)^2 - c^2) = 2 l1 l2 |sin(beta)|  (4 x the triangle's area; h^2 < 0: none)
        beta = atan2(s h, c)                              (s = -1 elbow up, +1 down)
        elbow E ~ (c + 2 l1^2) W - s h W_perp             (E's direction is all that is needed)

    and the joints q2 = alpha0 - atan2(E), q3 = -alpha0 - beta, q4 = atan2(E) + beta - phi.
    """

    def __init__(self, geo: ArmGeometry, size: int, pitch_unit_rad: float = 1.0):
        self.geo = geo
        self.size = size
        self.pitch_unit_rad = pitch_unit_rad
        l1, l2, l3 = geo.upper_mm, geo.forearm_mm, geo.tool_mm
        self.l3 = l3
        self.k_bend = l1 * l1 + l2 * l2
        self.k_elbow = 2 * l1 * l1  # D^2 + l1^2 - l2^2 from D^2 - l1^2 - l2^2
        self.w2 = (2 * l1 * l2) ** 2
        # |cos beta| <= 1 + tol  <=>  h^2 >= -tol * 8 (l1 l2)^2, to first order
        self.h2_tolerance = _COS_TOLERANCE * 8 * (l1 * l2) ** 2
        self.alpha0 = geo.alpha0_rad
        limits = geo.limits_rad + [-1e-9, 1e-9]
        self.lo, self.hi = limits[:, :1].copy(), limits[:, 1:].copy()  # (4, 1) for (4, n) rows
        # q2 = alpha0 - atan2(E) and q3 = -alpha0 - beta each span 2 pi around a constant; a wrap
        # that cannot bring a value inside its joint's limits is left out (the row fails either way).
        # _classify wraps the failures it reports on.
        q3_wraps = _wrap_can_reach_limits(-self.alpha0, *limits[2])
        self.wrapped_rows = slice(1, 4) if q3_wraps else slice(1, 4, 2)
        self.f = np.empty((8, size))  # rows are the work arrays; the first three also serve the wrap
        self.flags = np.empty((2, 4, size), dtype=bool)
        self.flag = np.empty(size, dtype=bool)

    def solve(self, x, y, z, phi, up, hint, q, ok) -> None:
        """Write q (4, n) rad joint-major and ok (n,): a solution within the joint limits."""
        n = x.shape[0]
        rw, zw, h, c, a, e_r, tmp, phi_rad = self.f[:, :n]
        flag = self.flag[:n]
        geo, l3 = self.geo, self.l3
        q1, q2, q3, q4 = q
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            if not (x.flags.contiguous and y.flags.contiguous):  # atan2 is twice as fast on these
                np.copyto(e_r, x)
                np.copyto(a, y)
                x, y = e_r, a
            if np.ndim(phi) and self.pitch_unit_rad != 1.0:
                phi = np.multiply(phi, self.pitch_unit_rad, out=phi_rad)
            np.arctan2(y, x, out=q1)
            np.square(x, out=rw)
            np.square(y, out=tmp)
            rw += tmp
            np.sqrt(rw, out=rw)  # r, the target's distance from the base axis
            np.less(rw, 1e-9, out=flag)
            if flag.any():  # on the base axis atan2 means nothing: use the hint
                q1[flag] = hint[flag] if np.ndim(hint) else hint
            # straight behind the base atan2 gives +pi (or -pi, for y = -0.0): the same direction
            # as the other, so take whichever the base's limits allow
            lo1, hi1 = geo.limits_rad[0]
            np.subtract(q1, 2 * math.pi, out=q1, where=(q1 > hi1) & (q1 - 2 * math.pi >= lo1))
            np.add(q1, 2 * math.pi, out=q1, where=(q1 < lo1) & (q1 + 2 * math.pi <= hi1))
            if np.ndim(phi) == 0:
                rw -= geo.shoulder_r_mm + l3 * math.cos(phi)
                np.subtract(z, geo.shoulder_z_mm + l3 * math.sin(phi), out=zw)
            else:
                np.multiply(phi, 0.5, out=h)
                np.tan(h, out=h)  # u
                np.square(h, out=tmp)
                tmp += 1.0
                np.divide(2.0 * l3, tmp, out=tmp)  # l3 (cos phi + 1)
                rw -= tmp
                rw -= geo.shoulder_r_mm - l3
                h *= tmp  # l3 sin phi
                np.subtract(z, h, out=zw)
                zw -= geo.shoulder_z_mm
            np.square(rw, out=c)
            np.square(zw, out=tmp)
            c += tmp
            c -= self.k_bend  # D^2 - l1^2 - l2^2 = 2 l1 l2 cos(beta)
            np.square(c, out=h)
            np.subtract(self.w2, h, out=h)  # (2 l1 l2 sin(beta))^2
            np.greater_equal(h, -self.h2_tolerance, out=ok)  # False for NaN too
            np.maximum(h, 0.0, out=h)
            np.sqrt(h, out=h)
            if np.ndim(up) == 0:
                if up:
                    np.negative(h, out=h)
            else:
                np.subtract(0.5, up, out=tmp)
                np.copysign(h, tmp, out=h)  # s h: negative for elbow up
            np.add(c, self.k_elbow, out=a)  # D^2 + l1^2 - l2^2
            np.multiply(a, rw, out=e_r)
            np.multiply(h, zw, out=tmp)
            e_r += tmp
            a *= zw
            np.multiply(h, rw, out=tmp)
            a -= tmp  # E_z
            np.arctan2(a, e_r, out=q2)  # the upper arm's elevation
            np.arctan2(h, c, out=q3)  # beta
            np.add(q2, q3, out=q4)
            q4 -= phi
            np.subtract(self.alpha0, q2, out=q2)
            np.subtract(-self.alpha0, q3, out=q3)
            blk = q[self.wrapped_rows]  # a view: wrap these rows into [-pi, pi] together
            w = self.f[:blk.shape[0], :n]
            np.multiply(blk, 1.0 / _TWO_PI, out=w)
            np.rint(w, out=w)
            w *= _TWO_PI
            blk -= w
            f_lo, f_hi = self.flags[:, :, :n]
            np.greater_equal(q, self.lo, out=f_lo)
            np.less_equal(q, self.hi, out=f_hi)
            f_lo &= f_hi
            np.logical_and.reduce(f_lo, axis=0, out=flag)
            ok &= flag


def _wrap_can_reach_limits(center_rad: float, lo_rad: float, hi_rad: float) -> bool:
    """Whether wrapping a value of [center - pi, center + pi] into [-pi, pi] can land it in [lo, hi]
    (or limits reaching past +-pi make an unwrapped value ambiguous: then it must be wrapped)."""
    if lo_rad < -np.pi or hi_rad > np.pi:
        return True
    if center_rad >= 0:  # (pi, center + pi] wraps to (-pi, center - pi]
        return lo_rad <= center_rad - np.pi
    return hi_rad >= center_rad + np.pi  # [center - pi, -pi) wraps to [center + pi, pi)


def _wrist_distance_mm(geo: ArmGeometry, x, y, z, phi) -> np.ndarray:
    """The wrist's distance from the shoulder (mm) for targets at pitch phi (rad): for failures."""
    r = np.hypot(x, y)
    return np.hypot(r - geo.shoulder_r_mm - geo.tool_mm * np.cos(phi),
                    z - geo.shoulder_z_mm - geo.tool_mm * np.sin(phi))


def _classify(geo, q, ok, x, y, z, phi, pitch_unit_rad=1.0):
    """Status, excess and offending joint per row; the detailed work is done for failures only.
    Sets the joint angles of failures to NaN."""
    n = q.shape[0]
    status = np.zeros(n, dtype=np.int8)
    excess = np.zeros(n)
    limit_joint = np.full(n, -1, dtype=np.int8)
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        return status, excess, limit_joint
    l1, l2 = geo.upper_mm, geo.forearm_mm
    lo, hi = geo.limits_rad[:, 0] - 1e-9, geo.limits_rad[:, 1] + 1e-9
    phib = phi if np.ndim(phi) == 0 else phi[bad] * pitch_unit_rad
    with np.errstate(invalid="ignore", over="ignore"):
        qb = wrap_angle(q[bad])
        db = _wrist_distance_mm(geo, x[bad], y[bad], z[bad], phib)
        cb = (db * db - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        over = np.maximum(qb - hi, lo - qb)
        over = np.where(np.isnan(over), -np.inf, over)
    worst = np.argmax(over, axis=1)
    st = np.full(bad.size, IKStatus.JOINT_LIMIT, dtype=np.int8)
    ex = over[np.arange(bad.size), worst] + 1e-9
    lj = worst.astype(np.int8)
    close = cb < -1 - _COS_TOLERANCE
    far = cb > 1 + _COS_TOLERANCE
    st[close], ex[close], lj[close] = IKStatus.TOO_CLOSE, (abs(l1 - l2) - db)[close], -1
    st[far], ex[far], lj[far] = IKStatus.BEYOND_REACH, (db - (l1 + l2))[far], -1
    finite = np.isfinite(x[bad]) & np.isfinite(y[bad]) & np.isfinite(z[bad]) & np.isfinite(phib)
    st[~finite], ex[~finite], lj[~finite] = IKStatus.NOT_FINITE, 0.0, -1
    status[bad], excess[bad], limit_joint[bad] = st, ex, lj
    q[bad] = np.nan
    return status, excess, limit_joint


PITCH_GRID_STEP_DEG = 0.5
_PITCH_GRID_RAD = np.radians(np.arange(-180.0, 180.0 + PITCH_GRID_STEP_DEG / 2, PITCH_GRID_STEP_DEG))


def reachable_pitch_intervals(
    geo: ArmGeometry,
    targets_mm: np.ndarray,
    elbow_up: np.ndarray | bool = True,
    feasible=None,
    chunk: int = 4096,
) -> list[list[tuple[float, float]]]:
    """For each target (N, 3) mm, the pitch intervals [(low_deg, high_deg), ...] that reach it.

    Scans pitch from -180 to 180 deg on a 0.5 deg grid for all targets at once, then refines every
    interval end by bisection to 0.001 deg. An empty list means no pitch reaches the target.
    ``feasible(targets, pitch_rad, elbow_up) -> bool array`` may add constraints (the servo range);
    by default it is the closed form's own verdict. Intervals narrower than the grid step can be
    missed.
    """
    t = np.atleast_2d(np.asarray(targets_mm, dtype=float))
    up = np.broadcast_to(np.asarray(elbow_up, dtype=bool), t.shape[:1])
    if feasible is None:
        def feasible(tt, pp, uu):
            return inverse(geo, tt, pp, uu).status == IKStatus.OK
    grid = _PITCH_GRID_RAD
    ok_rows = []
    for start in range(0, len(t), chunk):
        tt, uu = t[start:start + chunk, None, :], up[start:start + chunk, None]
        ok_rows.append(feasible(tt, grid[None, :], uu))
    ok = np.concatenate(ok_rows, axis=0) if ok_rows else np.zeros((0, grid.size), bool)

    # Interval ends: rising edges (infeasible -> feasible) and falling edges, on the grid.
    padded = np.pad(ok, ((0, 0), (1, 1)), constant_values=False)
    edges = np.diff(padded.astype(np.int8), axis=1)  # +1 rise before col, -1 fall after col-1
    rise_rows, rise_cols = np.nonzero(edges == 1)
    fall_rows, fall_cols = np.nonzero(edges == -1)
    lows = _refine(feasible, t, up, grid, rise_rows, rise_cols, rising=True)
    highs = _refine(feasible, t, up, grid, fall_rows, fall_cols - 1, rising=False)
    result: list[list[tuple[float, float]]] = [[] for _ in range(len(t))]
    for row, lo, hi in zip(rise_rows.tolist(), np.degrees(lows).tolist(), np.degrees(highs).tolist()):
        # Rounded inwards to 0.001 deg, so every pitch of a printed interval reaches the target.
        result[row].append((math.ceil(lo * 1000 - 1e-6) / 1000, math.floor(hi * 1000 + 1e-6) / 1000))
    return result


def _refine(feasible, t, up, grid, rows, cols, rising: bool) -> np.ndarray:
    """Bisect each interval end between a feasible grid pitch and its infeasible neighbour."""
    inside = grid[cols]
    if rising:
        outside = np.where(cols > 0, grid[np.maximum(cols - 1, 0)], grid[cols])
    else:
        outside = np.where(cols < grid.size - 1, grid[np.minimum(cols + 1, grid.size - 1)], grid[cols])
    if rows.size == 0:
        return inside
    tt, uu = t[rows], up[rows]
    for _ in range(14):  # 0.5 deg / 2^14 < 0.0001 deg
        mid = (inside + outside) / 2
        good = feasible(tt, mid, uu)
        inside = np.where(good, mid, inside)
        outside = np.where(good, outside, mid)
    return inside


def nearest_in_intervals(intervals: list[tuple[float, float]], preferred: float) -> float | None:
    """The value inside the intervals nearest ``preferred`` (same unit), or None if there are none."""
    best = None
    for lo, hi in intervals:
        candidate = min(max(preferred, lo), hi)
        if best is None or abs(candidate - preferred) < abs(best - preferred):
            best = candidate
    return best
