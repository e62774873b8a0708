"""A multicopter as a point mass with speed, climb-rate and acceleration limits.

The simulated relay vehicle (:mod:`~prfi_ros.mission.sim_vehicle`) moves with this: its
position and velocity in the vehicle's local ENU frame (m, m/s; origin its home on the
ground, ``z`` up). Each step steers towards a goal (a point to reach and stop at, a point
to hold, or a velocity) the way a multicopter's position controller does, within limits:

- horizontal speed at most the commanded ground speed (``DO_CHANGE_SPEED`` type 1,
  ArduCopter ``WPNAV_SPEED``), vertical speed at most the climb / descent speed;
- a straight line to a point is flown so that both limits hold (the leg lasts the longer
  of its horizontal and vertical parts, as ArduCopter and PX4 fly a 3-D leg);
- horizontal and vertical acceleration at most ``accel_mps2`` / ``accel_z_mps2``, and the
  approach to a point brakes so it stops there (v <= sqrt(2 a d)), or passes it at an exit
  speed (v <= sqrt(v_exit^2 + 2 a d));
- never below the ground (z >= 0).

>>> body = PointMass(Limits(speed_mps=2.0, climb_mps=1.0, descent_mps=1.0, accel_mps2=1.0))
>>> for _ in range(1500):
...     left = body.fly_to(np.array([10.0, 0.0, 0.0]), 0.02)
>>> bool(np.allclose(body.position, [10, 0, 0], atol=0.05)), round(body.peak_speed, 2)
(True, 2.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class Limits:
    """Speed (m/s) and acceleration (m/s^2) limits; ``speed_mps`` is horizontal."""

    speed_mps: float
    climb_mps: float
    descent_mps: float
    accel_mps2: float
    accel_z_mps2: float = 2.5


class PointMass:
    """Position (m, ENU) and velocity (m/s) of a vehicle steered within :class:`Limits`."""

    def __init__(self, limits: Limits, position: np.ndarray | None = None) -> None:
        self.limits = limits
        self.position = np.zeros(3) if position is None else np.asarray(position, float).copy()
        self.velocity = np.zeros(3)
        #: Largest speed (m/s) reached so far (for checks).
        self.peak_speed = 0.0

    # -- goals ------------------------------------------------------------------------

    def line_velocity(self, target: np.ndarray, exit_speed: float = 0.0) -> np.ndarray:
        """The velocity (m/s) that flies the straight line to ``target`` and passes it at
        ``exit_speed`` at most (0: stops there)."""
        lim = self.limits
        d = np.asarray(target, float) - self.position
        dist = float(np.linalg.norm(d))
        if dist < 1e-6:
            return np.zeros(3)
        unit = d / dist
        horizontal, vertical = math.hypot(unit[0], unit[1]), abs(float(unit[2]))
        vmax = lim.climb_mps if unit[2] > 0 else lim.descent_mps
        # Along-line speed and deceleration within the horizontal and vertical limits.
        speed = min(_ratio(lim.speed_mps, horizontal), _ratio(vmax, vertical))
        accel = min(_ratio(lim.accel_mps2, horizontal), _ratio(lim.accel_z_mps2, vertical))
        return unit * min(speed, math.sqrt(min(exit_speed, speed) ** 2 + 2.0 * accel * dist))

    def fly_to(self, target: np.ndarray, dt: float, exit_speed: float = 0.0) -> float:
        """One step of ``dt`` s towards ``target`` (passing it at ``exit_speed`` at most);
        the distance (m) left."""
        self.step(self.line_velocity(target, exit_speed), dt)
        return float(np.linalg.norm(np.asarray(target, float) - self.position))

    def fly_velocity(self, velocity: np.ndarray, dt: float) -> None:
        """One step of ``dt`` s towards flying ``velocity`` (m/s, ENU; the vertical part
        capped at the climb / descent speed)."""
        v = np.asarray(velocity, float).copy()
        v[2] = min(max(v[2], -self.limits.descent_mps), self.limits.climb_mps)
        self.step(v, dt)

    def stopping_point(self) -> np.ndarray:
        """Where the vehicle comes to rest braking at its limits from now (m)."""
        lim = self.limits
        v = self.velocity
        horizontal = float(np.hypot(v[0], v[1]))
        out = self.position.copy()
        if horizontal > 0:
            out[:2] += v[:2] / horizontal * horizontal**2 / (2 * lim.accel_mps2)
        out[2] += v[2] * abs(v[2]) / (2 * lim.accel_z_mps2)
        out[2] = max(out[2], 0.0)
        return out

    # -- motion -----------------------------------------------------------------------

    def step(self, wanted: np.ndarray, dt: float) -> None:
        """Change the velocity towards ``wanted`` within the acceleration limits, move."""
        lim = self.limits
        dv = np.asarray(wanted, float) - self.velocity
        dh = float(np.hypot(dv[0], dv[1]))
        if dh > lim.accel_mps2 * dt:
            dv[:2] *= lim.accel_mps2 * dt / dh
        dv[2] = min(max(dv[2], -lim.accel_z_mps2 * dt), lim.accel_z_mps2 * dt)
        before = self.velocity.copy()
        self.velocity = self.velocity + dv
        self.position = self.position + 0.5 * (before + self.velocity) * dt
        if self.position[2] <= 0.0:
            self.position[2] = 0.0
            self.velocity[2] = max(self.velocity[2], 0.0)
        self.peak_speed = max(self.peak_speed, float(np.linalg.norm(self.velocity)))

    def fall(self, dt: float, gravity: float = 9.81) -> None:
        """Motors off: fall (no drag) until on the ground, where it stops."""
        self.velocity[2] -= gravity * dt
        self.position = self.position + self.velocity * dt
        if self.position[2] <= 0.0:
            self.position[2] = 0.0
            self.velocity[:] = 0.0

    @property
    def on_ground(self) -> bool:
        """True if at ground level and not climbing."""
        return self.position[2] <= 0.02 and self.velocity[2] <= 0.0


def _ratio(limit: float, share: float) -> float:
    """``limit / share``: the along-line value that keeps one component at ``limit``."""
    return limit / share if share > 1e-9 else math.inf
