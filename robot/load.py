"""The arm's own weight on its joints (the profile's ``[load]``), and how far it bends a position
loop: the feed-forward the runtime adds to the goals (docs/runtime.md), and the emulator's load.

A joint's torque is the derivative of the links' potential energy by its angle (numerically, on the
arm's own kinematics, all poses at once); the base joint carries none. A servo in position mode
without integral gain balances a torque with PWM = K_P e (K_P = Position P Gain / 128, e-Manual's
position controller), and PWM 885 (100 %) is the stall torque: so it sits e = PWM / K_P ticks off
its goal, once the torque exceeds what the gearbox's static friction holds for free.
"""

from __future__ import annotations

import numpy as np

from . import servo_map

G_M_S2 = 9.80665
PWM_FULL = 885  # the XM430's PWM Limit at its top: 100 % of the supply
_STEP_RAD = 1e-4  # the finite difference's half step


def potential_j(robot, links, q_rad) -> np.ndarray:
    """The links' potential energy (N,) J at poses (N, 4) rad."""
    frames = robot.frames(np.atleast_2d(q_rad))
    z_m = frames[:, :, 2, 3] / 1000.0
    energy = np.zeros(len(z_m))
    for link in links:
        a, b = z_m[:, link.from_frame], z_m[:, link.to_frame]
        energy += link.mass_kg * G_M_S2 * (a + link.com_share * (b - a))
    return energy


def torques_nm(robot, links, q_rad) -> np.ndarray:
    """The weight's torque (N, 4) N·m on each joint, in the joint's positive direction, at poses
    (N, 4) rad."""
    q = np.atleast_2d(np.asarray(q_rad, dtype=float))
    n = len(q)
    probes = np.repeat(q[:, None, :], 8, axis=1)  # (N, 8, 4): joint j +h, then -h
    for j in range(4):
        probes[:, 2 * j, j] += _STEP_RAD
        probes[:, 2 * j + 1, j] -= _STEP_RAD
    v = potential_j(robot, links, probes.reshape(-1, 4)).reshape(n, 8)
    return -(v[:, 0::2] - v[:, 1::2]) / (2 * _STEP_RAD)


def pushing_pwm(robot, load, q_rad, friction_nm: float) -> np.ndarray:
    """The PWM (N, 4) the weight pushes each servo with beyond ``friction_nm``, in the servo's own
    +tick direction."""
    tau = torques_nm(robot, load.links, q_rad)
    beyond = np.sign(tau) * np.maximum(np.abs(tau) - friction_nm, 0.0)
    gain, _ = servo_map.tick_gain_and_zero(robot.profile)
    return beyond / load.stall_torque_nm * PWM_FULL * np.sign(gain)[:4]


def sag_ticks(robot, q_rad, p_gain: float) -> np.ndarray:
    """How far (N, 4) ticks the weight holds each joint's servo off its goal at poses (N, 4) rad,
    with Position P Gain ``p_gain`` and the profile's static friction, signed as Present Position
    minus Goal Position. Zeros when the profile has no ``[load]``."""
    q = np.atleast_2d(np.asarray(q_rad, dtype=float))
    load = robot.profile.load
    if load is None or p_gain <= 0:
        return np.zeros((len(q), 4))
    return pushing_pwm(robot, load, q, load.static_friction_nm) / (p_gain / 128.0)
