"""Robot profiles: everything about one arm, as data, loaded from TOML and validated.

A profile is found by name (a built-in file in ``armscript/robot/profiles/``) or by path. Every
error names the file and the key and says what is expected; see ``docs/robot-profile.md``.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import ProfileError

PROFILE_FORMAT = 1
MAX_BACKLASH_DEG = 5.0  # more play than this is a loose joint to fix, not to compensate


@dataclass(frozen=True)
class Joint:
    """One revolute joint. ``origin_mm`` is its position in the previous joint's frame."""

    name: str
    axis: str  # "y" or "z"
    origin_mm: tuple[float, float, float]
    limits_rad: tuple[float, float]
    servo_id: int


@dataclass(frozen=True)
class ServoMapping:
    """Joint angle to servo ticks: ``tick = zero_tick + direction * (rad + offset) * ticks_per_rev / 2pi``."""

    ticks_per_rev: int
    zero_tick: int
    tick_range: tuple[int, int]
    offset_rad: tuple[float, ...]
    direction: tuple[int, ...]
    # the play between each motor and its link (rad): the encoder sees the motor, the tool the link;
    # the compiled ticks lead the links by half of it in their direction of motion (robot/backlash.py)
    backlash_rad: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Gripper:
    """The gripper servo: opening in mm between the fingers, linear between two ticks."""

    servo_id: int
    closed_tick: int
    open_tick: int
    opening_mm: tuple[float, float]
    max_current_ma: float
    default_force_percent: float
    move_time_s: float = 0.6


@dataclass(frozen=True)
class Limits:
    """Motion limits. Speeds in rad/s, accelerations in rad/s^2, distances in mm."""

    max_speed_rad_s: float
    speed_margin: float
    max_acceleration_rad_s2: float
    table_clearance_mm: float

    @property
    def planning_speed_rad_s(self) -> float:
        """The joint speed the planner may use: the servo's speed times the margin."""
        return self.max_speed_rad_s * self.speed_margin


@dataclass(frozen=True)
class CollisionModel:
    """The arm's parts as capsules (``collision.LinkShape``), the margin every part keeps from
    every object, and the pairs of parts not joined to each other (checked for self-collision)."""

    links: tuple
    margin_mm: float
    self_pairs: tuple[tuple[int, int], ...]

    def margin_for(self, setting_mm: float | None) -> float:
        """The margin in force: a program's ``collision margin`` setting, else the profile's."""
        return float(setting_mm) if setting_mm is not None else self.margin_mm

    @property
    def finger_tip_mm(self) -> float:
        """How far the fingers reach round the tool point, mm: the most any finger capsule with an
        end in the tool frame reaches from the tool point (0 with no such finger). A cube thinner
        than twice this cannot be held at its middle without the fingers reaching below it."""
        from .collision import FRAME_INDEX

        tool = FRAME_INDEX["tool"]
        return max([link.radius_mm + float(np.linalg.norm(end)) for link in self.links if link.finger
                    for frame, end in ((link.a_frame, link.a_mm), (link.b_frame, link.b_mm)) if frame == tool],
                   default=0.0)


@dataclass(frozen=True)
class LoadLink:
    """One link's weight: ``mass_kg`` with its centre of mass ``com_share`` of the way from frame
    ``from_frame`` to frame ``to_frame`` (indices into kinematics.FRAME_NAMES)."""

    mass_kg: float
    from_frame: int
    to_frame: int
    com_share: float


@dataclass(frozen=True)
class LoadModel:
    """The arm's own weight as its joints feel it (``[load]``): the links, the servo's stall torque
    (N·m at PWM 100 %) and the static friction its gearbox holds without PWM (N·m)."""

    links: tuple[LoadLink, ...]
    stall_torque_nm: float
    static_friction_nm: float


@dataclass(frozen=True)
class RobotProfile:
    """A validated robot profile. ``digest`` is the SHA-256 of the file's bytes."""

    name: str
    description: str
    source: str
    digest: str
    baud_rate: int
    protocol: float
    model_number: int
    control_period_s: float
    joints: tuple[Joint, ...]
    tool_mm: tuple[float, float, float]
    servo: ServoMapping
    limits: Limits
    gripper: Gripper
    home_rad: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    base_play_gain: float = 0.0
    # how far the pen's tip is beyond the tool point, along the tool's x axis (mm): a drawing's
    # points are the tip's ([drawing] pen_tip_mm; 0: the tip at the tool point)
    pen_tip_mm: float = 0.0
    collision: CollisionModel | None = None  # None: the profile has no [collision] table
    load: LoadModel | None = None  # None: no [load] table (no feed-forward of the arm's weight)

    @property
    def joint_limits_rad(self) -> np.ndarray:
        """(4, 2) array of [low, high] per joint, radians."""
        return np.array([j.limits_rad for j in self.joints], dtype=float)

    @property
    def servo_ids(self) -> tuple[int, ...]:
        """IDs of the joint servos followed by the gripper's."""
        return tuple(j.servo_id for j in self.joints) + (self.gripper.servo_id,)


def builtin_profiles() -> list[str]:
    """Names of the profiles shipped with armscript."""
    folder = resources.files("armscript.robot.profiles")
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_profile(name_or_path: str | Path) -> RobotProfile:
    """Load a profile by built-in name (``"openmanipulator-x"``) or by path to a ``.toml`` file.

    Raises ``ProfileError`` naming the file and key for anything missing or malformed.
    """
    return parse_profile(*read_profile_bytes(name_or_path))


def read_profile_bytes(name_or_path: str | Path) -> tuple[bytes, str]:
    """(the bytes of a profile, the name errors give it): a built-in name or a ``.toml`` path."""
    text_name = str(name_or_path)
    if not text_name.strip():
        raise ProfileError('""', None, "the robot's name is empty",
                           help=f"name a built-in profile ({', '.join(builtin_profiles())}) or a .toml file")
    path = Path(text_name)
    if path.suffix == ".toml" or path.exists():
        if path.is_dir():
            raise ProfileError(text_name, None, "is a folder, not a profile file",
                               help=f"give a .toml file, or a built-in profile: {', '.join(builtin_profiles())}")
        if not path.is_file():
            raise ProfileError(text_name, None, "no such profile file",
                               help=f"built-in profiles: {', '.join(builtin_profiles())}")
        try:
            return path.read_bytes(), text_name
        except OSError as exc:
            raise ProfileError(text_name, None, f"cannot read the profile: {exc.strerror}") from None
    resource = resources.files("armscript.robot.profiles") / f"{text_name}.toml"
    if not resource.is_file():
        raise ProfileError(text_name, None, "unknown robot profile",
                           help=f"built-in profiles: {', '.join(builtin_profiles())}; "
                                "or give a path to a .toml profile")
    return resource.read_bytes(), f"<built-in>/{text_name}.toml"


def parse_profile(data: bytes, source: str) -> RobotProfile:
    """Validate the bytes of a TOML profile; ``source`` names it in errors."""
    try:
        raw = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ProfileError(source, None, "the profile is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(source, None, f"not valid TOML: {exc}") from None
    r = _Reader(raw, source)
    fmt = r.integer("format")
    if fmt != PROFILE_FORMAT:
        raise ProfileError(source, "format", f"unsupported profile format {fmt}",
                           help=f"this armscript reads format {PROFILE_FORMAT}")
    joints_raw = r.get("joints", list)
    if len(joints_raw) != 4:
        raise ProfileError(source, "joints", f"expected 4 [[joints]] tables, found {len(joints_raw)}",
                           help="the analytic solver handles a base joint and three pitch joints")
    joints = tuple(_joint(_Reader(j, source, f"joints[{i}]"), i) for i, j in enumerate(joints_raw))
    servo_ids = [j.servo_id for j in joints]

    tool = r.sub("tool")
    tool_mm = tool.vector("origin_mm", 3)
    if abs(tool_mm[1]) > 1e-9 or abs(tool_mm[2]) > 1e-9:
        raise ProfileError(source, "tool.origin_mm", "the tool point must lie on joint 4's x axis",
                           help="give it as [length_mm, 0, 0]")
    if abs(joints[3].origin_mm[1]) > 1e-9 or abs(joints[3].origin_mm[2]) > 1e-9:
        raise ProfileError(source, "joints[3].origin_mm", "the forearm must lie on joint 3's x axis",
                           help="give it as [length_mm, 0, 0]")

    s = r.sub("servo")
    ticks_per_rev = s.integer("ticks_per_rev", low=2)
    tick_range = s.vector("tick_range", 2, integer=True)
    if not tick_range[0] < tick_range[1]:
        raise ProfileError(source, "servo.tick_range", "limits out of order",
                           help="give [low, high] with low < high")
    offsets = s.vector("offset_deg", 4)
    direction = s.vector("direction", 4, integer=True)
    if any(d not in (-1, 1) for d in direction):
        raise ProfileError(source, "servo.direction", "each direction must be 1 or -1")
    backlash = s.vector("backlash_deg", 4) if "backlash_deg" in s.table else [0.0] * 4
    if any(not 0.0 <= v <= MAX_BACKLASH_DEG for v in backlash):
        raise ProfileError(source, "servo.backlash_deg", f"each joint's play must be 0 to {MAX_BACKLASH_DEG:g}°",
                           help="measure it (docs/robot-profile.md: programs/play.arm draws the marks to measure)")
    servo = ServoMapping(
        ticks_per_rev=ticks_per_rev,
        zero_tick=s.integer("zero_tick", low=tick_range[0], high=tick_range[1]),
        tick_range=(int(tick_range[0]), int(tick_range[1])),
        offset_rad=tuple(math.radians(v) for v in offsets),
        direction=tuple(int(d) for d in direction),
        backlash_rad=tuple(math.radians(v) for v in backlash),
    )

    lim = r.sub("limits")
    limits = Limits(
        max_speed_rad_s=math.radians(lim.number("max_speed_deg_s", low=1e-6)),
        speed_margin=lim.number("speed_margin", low=1e-3, high=1.0),
        max_acceleration_rad_s2=math.radians(lim.number("max_acceleration_deg_s2", low=1e-6)),
        table_clearance_mm=lim.number("table_clearance_mm", low=0.0),
    )

    g = r.sub("gripper")
    opening = g.vector("opening_mm", 2)
    if not 0 <= opening[0] < opening[1]:
        raise ProfileError(source, "gripper.opening_mm", "limits out of order",
                           help="give [closed_mm, open_mm] with 0 <= closed < open")
    gripper = Gripper(
        servo_id=g.integer("servo_id", low=0, high=252),
        closed_tick=g.integer("closed_tick", low=tick_range[0], high=tick_range[1]),
        open_tick=g.integer("open_tick", low=tick_range[0], high=tick_range[1]),
        opening_mm=(opening[0], opening[1]),
        max_current_ma=g.number("max_current_ma", low=1.0),
        default_force_percent=g.number("default_force_percent", low=1.0, high=100.0),
        move_time_s=g.number("move_time_s", low=0.01, high=10.0),
    )
    if gripper.closed_tick == gripper.open_tick:
        raise ProfileError(source, "gripper.open_tick", "open and closed ticks are the same")
    all_ids = servo_ids + [gripper.servo_id]
    if len(set(all_ids)) != len(all_ids):
        raise ProfileError(source, "joints.servo_id", f"servo IDs repeat: {all_ids}",
                           help="every servo on the bus needs its own ID")

    home = tuple(r.sub("home").vector("joints_rad", 4))
    for i, (v, j) in enumerate(zip(home, joints)):
        if not j.limits_rad[0] <= v <= j.limits_rad[1]:
            raise ProfileError(source, "home.joints_rad", f"joint {i + 1} of the home pose is outside its limits",
                               help=f"give an angle within {j.limits_rad[0]}..{j.limits_rad[1]} rad")
    drawing = r.sub("drawing")
    base_play_gain = drawing.number("base_play_gain", low=0.0, high=1.0)
    pen_tip_mm = drawing.number("pen_tip_mm", low=0.0, high=200.0, default=0.0)

    collision = _collision(r.sub("collision"), source) if "collision" in r.table else None
    load = _load(r.sub("load"), source) if "load" in r.table else None

    bus = r.sub("bus")
    protocol = bus.number("protocol")
    if protocol != 2.0:
        raise ProfileError(source, "bus.protocol", f"protocol {protocol} is not supported",
                           help="armscript speaks Dynamixel Protocol 2.0")
    return RobotProfile(
        name=r.string("name"),
        description=r.string("description", default=""),
        source=source,
        digest=hashlib.sha256(data).hexdigest(),
        baud_rate=bus.integer("baud_rate", low=9600, high=4_500_000),
        protocol=protocol,
        model_number=bus.integer("model_number", low=0, high=65535),
        control_period_s=bus.number("control_period_s", low=0.001, high=1.0),
        joints=joints,
        tool_mm=(tool_mm[0], tool_mm[1], tool_mm[2]),
        servo=servo,
        limits=limits,
        gripper=gripper,
        home_rad=home,
        base_play_gain=base_play_gain,
        pen_tip_mm=pen_tip_mm,
        collision=collision,
        load=load,
    )


def _collision(r: "_Reader", source: str) -> CollisionModel:
    from .collision import LinkShape

    links = []
    tables = r.get("links", list)
    for i, table in enumerate(tables):
        lr = _Reader(table, source, f"collision.links[{i}]")
        frames = [_frame_index(lr, f"{end}_frame", source) for end in ("from", "to")]
        finger = lr.integer("finger", low=-1, high=1) if "finger" in lr.table else 0
        links.append(LinkShape(lr.string("name"), frames[0], tuple(lr.vector("from_mm", 3)), frames[1],
                               tuple(lr.vector("to_mm", 3)), lr.number("radius_mm", low=0.0, high=500.0), finger))
    names = [link.name for link in links]
    if len(set(names)) != len(names):
        raise ProfileError(source, "collision.links", "two parts have the same name")
    pairs = []
    for pair in r.get("self_pairs", list):
        if not (isinstance(pair, list) and len(pair) == 2 and all(p in names for p in pair)):
            raise ProfileError(source, "collision.self_pairs", f"{pair!r} is not a pair of part names",
                               help="parts: " + ", ".join(names))
        pairs.append((names.index(pair[0]), names.index(pair[1])))
    return CollisionModel(tuple(links), r.number("margin_mm", low=0.0, high=100.0), tuple(pairs))


def _frame_index(r: "_Reader", key: str, source: str) -> int:
    """The frame named at ``key`` (kinematics.FRAME_NAMES), as its index."""
    from .collision import FRAME_INDEX

    frame = r.string(key)
    if frame not in FRAME_INDEX:
        raise ProfileError(source, r.key(key), f"unknown frame {frame!r}", help="frames: " + ", ".join(FRAME_INDEX))
    return FRAME_INDEX[frame]


def _load(r: "_Reader", source: str) -> LoadModel:
    links = []
    for i, table in enumerate(r.get("links", list)):
        lr = _Reader(table, source, f"load.links[{i}]")
        frames = [_frame_index(lr, f"{end}_frame", source) for end in ("from", "to")]
        links.append(LoadLink(lr.number("mass_kg", low=0.0, high=100.0), frames[0], frames[1],
                              lr.number("com_share", low=0.0, high=1.0)))
    return LoadModel(tuple(links), r.number("stall_torque_nm", low=0.01, high=1000.0),
                     r.number("static_friction_nm", low=0.0, high=1000.0))


def _joint(r: "_Reader", index: int) -> Joint:
    axis = r.string("axis")
    expected = "z" if index == 0 else "y"
    if axis != expected:
        raise ProfileError(r.source, r.key("axis"), f"joint {index + 1} must turn about {expected}, not {axis!r}",
                           help="the analytic solver needs a base joint about z and pitch joints about y")
    origin = r.vector("origin_mm", 3)
    if abs(origin[1]) > 1e-9:
        raise ProfileError(r.source, r.key("origin_mm"), "joint origins must have y = 0",
                           help="all links lie in the arm's vertical plane")
    if index == 0 and (origin[0] != 0):
        raise ProfileError(r.source, r.key("origin_mm"), "the base joint must sit on the z axis",
                           help="the robot frame's origin is on the base joint axis")
    limits = r.vector("limits_rad", 2)
    if not limits[0] < limits[1]:
        raise ProfileError(r.source, r.key("limits_rad"), f"limits out of order: {limits[0]} >= {limits[1]}",
                           help="give [low, high] in radians with low < high")
    if limits[0] < -math.pi - 1e-6 or limits[1] > math.pi + 1e-6:
        raise ProfileError(r.source, r.key("limits_rad"), "limits beyond +-pi radians",
                           help="limits are radians: did you give degrees?")
    return Joint(
        name=r.string("name"),
        axis=axis,
        origin_mm=(origin[0], origin[1], origin[2]),
        limits_rad=(limits[0], limits[1]),
        servo_id=r.integer("servo_id", low=0, high=252),
    )


class _Reader:
    """Typed access to one TOML table; errors carry the dotted key."""

    def __init__(self, table: object, source: str, prefix: str = ""):
        self.source = source
        self.prefix = prefix
        if not isinstance(table, dict):
            raise ProfileError(source, prefix or None, "expected a table")
        self.table = table

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def get(self, name: str, kind: type, default: object = ...) -> object:
        if name not in self.table:
            if default is not ...:
                return default
            raise ProfileError(self.source, self.key(name), "missing key")
        value = self.table[name]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
            raise ProfileError(self.source, self.key(name),
                               f"expected {_KIND_NAMES[kind]}, found {type(value).__name__} {value!r}")
        return value

    def sub(self, name: str) -> "_Reader":
        return _Reader(self.get(name, dict), self.source, self.key(name))

    def string(self, name: str, default: object = ...) -> str:
        return self.get(name, str, default)  # type: ignore[return-value]

    def number(self, name: str, low: float | None = None, high: float | None = None,
               default: object = ...) -> float:
        value = self.get(name, float, default)
        self._range(name, value, low, high)
        return value  # type: ignore[return-value]

    def integer(self, name: str, low: int | None = None, high: int | None = None) -> int:
        value = self.get(name, int)
        self._range(name, value, low, high)
        return value  # type: ignore[return-value]

    def vector(self, name: str, length: int, integer: bool = False) -> list:
        value = self.get(name, list)
        kind = int if integer else (int, float)
        if len(value) != length or not all(isinstance(v, kind) and not isinstance(v, bool) for v in value):
            what = "integers" if integer else "numbers"
            raise ProfileError(self.source, self.key(name), f"expected a list of {length} {what}, found {value!r}")
        if not all(math.isfinite(v) for v in value):
            raise ProfileError(self.source, self.key(name), "values must be finite")
        return [int(v) if integer else float(v) for v in value]

    def _range(self, name: str, value: float, low: float | None, high: float | None) -> None:
        if not math.isfinite(value):
            raise ProfileError(self.source, self.key(name), "value must be finite")
        if low is not None and value < low:
            raise ProfileError(self.source, self.key(name), f"{value} is below the smallest allowed, {low}")
        if high is not None and value > high:
            raise ProfileError(self.source, self.key(name), f"{value} is above the largest allowed, {high}")


_KIND_NAMES = {str: "a string", float: "a number", int: "an integer", list: "a list", dict: "a table"}
