"""armscript.robot: robot profiles, kinematics, servo mapping, the bus, the emulator, the runtime."""

from .errors import ArmError, ProfileError, ServoRangeError, UsageError
from .kinematics import FRAME_NAMES, IKStatus
from .model import IKResult, Robot, load_robot, load_robot_shared
from .profile import RobotProfile, builtin_profiles, load_profile

__all__ = [
    "ArmError", "ProfileError", "ServoRangeError", "UsageError", "FRAME_NAMES", "IKStatus",
    "IKResult", "Robot", "load_robot", "load_robot_shared", "RobotProfile", "builtin_profiles", "load_profile",
]
