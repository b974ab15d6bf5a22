"""The arm's own weight, as the emulated joints feel it: why a position loop without integral gain
stops short under load, and why the runtime's end-of-move correction exists (report §2.4).

The links' masses are the profile's ``[load]`` (ROBOTIS's URDF ``<inertial>`` of link3, link4 and
link5), and the torques come from ``robot.load``, the same physics the runtime's feed-forward uses.
What the emulated gearbox holds by friction is the emulator's own: ``friction_nm`` (default
``FRICTION_NM``, an assumption, as no datasheet gives it, chosen so the loaded shoulder of an
outstretched arm stops a few ticks short, as the report observed on the real arm). A test sets it
apart from the profile's estimate to show the runtime's running correction takes the difference.
"""

from __future__ import annotations

import numpy as np

FRICTION_NM = 0.3  # assumed static friction of the emulated gearbox, held without PWM


class GravityLoad:
    """Per joint, the PWM (servo units, signed in the servo's own +tick direction) that the
    arm's weight pushes with, beyond what the gearbox's friction holds, at a pose."""

    def __init__(self, robot=None, friction_nm: float = FRICTION_NM):
        from armscript.robot import load_robot

        self.robot = robot or load_robot()
        if self.robot.profile.load is None:
            raise ValueError(f"profile {self.robot.profile.name!r} has no [load]: the emulator cannot weigh its arm")
        self.friction_nm = friction_nm

    def torques_nm(self, q_rad) -> np.ndarray:
        """The weight's torque (4,) N·m on each joint, in the joint's positive direction."""
        from armscript.robot import load

        return load.torques_nm(self.robot, self.robot.profile.load.links, q_rad)[0]

    def pwm(self, q_rad) -> np.ndarray:
        """The PWM (4,) the weight pushes each servo with, beyond friction, in +tick terms."""
        from armscript.robot import load

        return load.pushing_pwm(self.robot, self.robot.profile.load, q_rad, self.friction_nm)[0]
