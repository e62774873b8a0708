"""How a vehicle answers a streamed velocity command: a delay, a PI velocity loop, drag.

The timed mode (:mod:`~prfi_ros.mission.timed`) sends a velocity 20 times a second; a real
autopilot flies it late and smoothed. :class:`VehicleResponse` models that per vehicle:
the command ``u`` (m/s, ENU) reaches the velocity controller ``delay_s`` late; the
horizontal velocity ``v`` follows it through a proportional-integral loop against drag,
with the acceleration at most ``accel_mps2``; the vertical one as a first-order lag::

    a = sat(p * (u - v) + s - drag * v, accel_mps2),  ds/dt = i * (u - v)   (horizontal)
    dv_z/dt = (u_z - v_z) / tau_z

(PX4 SITL's slow creep to a commanded speed is the integral winding up against drag.)
:func:`fit_response` fits the parameters to a recording of commands and flown velocities
(``benchmarks/sitl_flight.py --timed --json``, then ``benchmarks/fit_response.py``); the
fitted values for ArduCopter and PX4 SITL, with where and how they were measured, are in
:mod:`~prfi_ros.mission.sitl_calibration` (:func:`sitl_response`). :func:`simulate_velocity`
flies a command sequence through the model; the closed loop (the timed mode's controller
against the model) is :func:`~prfi_ros.mission.replay.replay_timed`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from prfi_ros.mission.errors import MissionConfigError

#: Integration step of the model (s).
DT = 0.01


@dataclass(frozen=True)
class VehicleResponse:
    """Response of a vehicle's velocity control to a velocity command (s, 1/s, 1/s², m/s²)."""

    delay_s: float = 0.1
    p_per_s: float = 2.5
    i_per_s2: float = 1.0
    drag_per_s: float = 0.0
    accel_mps2: float = 3.0
    tau_z_s: float = 0.5

    def step(
        self,
        v: np.ndarray,
        s: np.ndarray,
        u: np.ndarray,
        dt: float = DT,
        ff: float = 0.0,
        accel: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(velocity m/s, integral m/s²)`` ``dt`` s after ``(v, s)`` under the command
        ``u`` (already delayed) with ``ff * u``, or ``accel`` if given (m/s², ENU, its
        horizontal part), sent as the acceleration feed-forward (see
        :class:`~prfi_ros.mission.timed.Controller`)."""
        e = u[:2] - v[:2]
        a = self.p_per_s * e + s - self.drag_per_s * v[:2]
        a = a + (ff * u[:2] if accel is None else np.asarray(accel, dtype=float)[:2])
        norm = float(np.hypot(a[0], a[1]))
        limited = norm > self.accel_mps2
        if limited:
            a *= self.accel_mps2 / norm
        else:  # no integral wind-up while the acceleration is limited
            s = s + self.i_per_s2 * e * dt
        out = v.copy()
        out[:2] = v[:2] + a * dt
        out[2] = v[2] + (u[2] - v[2]) * min(1.0, dt / max(self.tau_z_s, 1e-3))
        return out, s

    def lead_s(self, ff: float = 0.0) -> float:
        """How long before the plan a horizontal speed change is best commanded (s): the mean
        delay of the response to a 2.5 m/s step (then a vehicle ends up on the plan), with
        the acceleration feed-forward ``ff`` (1/s)."""
        return _mean_delay(self, ff)

    @property
    def lead_z_s(self) -> float:
        """The same for a vertical speed change (s)."""
        return self.delay_s + self.tau_z_s

    def to_dict(self) -> dict[str, float]:
        """The parameters by name."""
        return asdict(self)


def _mean_delay(
    model: VehicleResponse, ff: float, step_mps: float = 2.5, horizon_s: float = 30.0
) -> float:
    t = np.arange(0.0, horizon_s, 0.05)
    flown = simulate_velocity(model, np.array([0.0]), np.array([[step_mps, 0.0, 0.0]]), t, ff=ff)
    return float(np.trapezoid(1.0 - flown[:, 0] / step_mps, t))


def simulate_velocity(
    response: VehicleResponse,
    t_cmd: np.ndarray,
    v_cmd: np.ndarray,
    times: np.ndarray,
    v0: np.ndarray | None = None,
    ff: float = 0.0,
) -> np.ndarray:
    """Velocities (m/s, ``(len(times), 3)``) the model flies at ``times`` (s, increasing)
    when the commands ``v_cmd[i]`` are sent at ``t_cmd[i]`` (held until the next one, with
    the acceleration feed-forward ``ff`` times it), starting at ``v0`` (default: hovering)
    and, if moving, in steady state."""
    t_cmd = np.asarray(t_cmd, dtype=float)
    v_cmd = np.asarray(v_cmd, dtype=float).reshape(-1, 3)
    times = np.asarray(times, dtype=float)
    grid = np.arange(times[0], times[-1] + DT, DT)
    held = _held_commands(t_cmd, v_cmd, grid - response.delay_s)
    v = np.zeros(3) if v0 is None else np.asarray(v0, dtype=float).copy()
    s = (response.drag_per_s - ff) * v[:2]  # the integral that holds v against drag
    out = np.empty((len(grid), 3))
    for i, u in enumerate(held):
        out[i] = v
        v, s = response.step(v, s, u, ff=ff)
    return np.stack([np.interp(times, grid, out[:, j]) for j in range(3)], axis=1)


def _held_commands(t_cmd: np.ndarray, v_cmd: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """The mean command (each held until the next; zero before the first) over
    ``[start, start + DT]`` for each start: smooth in the delay, so it can be fitted."""
    edges = np.append(t_cmd, t_cmd[-1] + 1e6)
    area = np.vstack([np.zeros(3), np.cumsum(v_cmd * np.diff(edges)[:, None], axis=0)])
    out = np.empty((len(starts), 3))
    for j in range(3):
        cum = np.interp(starts, edges, area[:, j], left=0.0)
        out[:, j] = (np.interp(starts + DT, edges, area[:, j], left=0.0) - cum) / DT
    return out


def fit_response(
    flights: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
    ff: float = 0.0,
) -> tuple[VehicleResponse, float]:
    """The :class:`VehicleResponse` whose velocities best match the flown ones (least
    squares over every flight), and the RMS velocity error left (m/s).

    Each flight is ``(t_cmd s, v_cmd m/s (n, 3), t_flown s, v_flown m/s (m, 3))``: the
    commands sent (with the acceleration feed-forward ``ff`` times them) and the velocities
    the vehicle reported."""
    from scipy.optimize import least_squares

    pieces = []
    for t_cmd, v_cmd, t_flown, v_flown in flights:
        t_flown = np.asarray(t_flown, dtype=float)
        v_flown = np.asarray(v_flown, dtype=float).reshape(-1, 3)
        keep = (t_flown >= t_cmd[0]) & (t_flown <= t_cmd[-1])
        pieces.append(
            (np.asarray(t_cmd, float), np.asarray(v_cmd, float), t_flown[keep], v_flown[keep])
        )

    def residual(p: np.ndarray) -> np.ndarray:
        model = VehicleResponse(*p)
        out = [
            (simulate_velocity(model, tc, vc, tf, v0=vf[0], ff=ff) - vf).ravel()
            for tc, vc, tf, vf in pieces
        ]
        return np.concatenate(out)

    start = np.array([0.2, 2.0, 0.5, 0.2, 3.0, 0.5])
    low = [0.0, 0.2, 0.0, 0.0, 0.5, 0.05]
    high = [1.0, 10.0, 10.0, 3.0, 20.0, 3.0]
    fit = least_squares(residual, start, bounds=(low, high), diff_step=1e-3)
    rms = float(np.sqrt(np.mean(fit.fun**2)))
    return VehicleResponse(*(float(x) for x in fit.x)), rms


def sitl_response(autopilot: str) -> VehicleResponse:
    """The response fitted to ``autopilot``'s SITL vehicle (``ardupilot`` or ``px4``)."""
    from prfi_ros.mission.sitl_calibration import CALIBRATION

    if autopilot not in CALIBRATION:
        raise MissionConfigError(
            "autopilot", f"no SITL response for {autopilot!r}; known: {', '.join(CALIBRATION)}"
        )
    return VehicleResponse(**CALIBRATION[autopilot]["response"])


def sitl_control(autopilot: str) -> dict:
    """How the timed mode flies ``autopilot``'s SITL vehicle (``accel_ff_per_s``,
    ``speed_margin_mps``, ``reserve_margin_mps``, ``push_per_s``, ``flight_params``,
    ``ahead_s``: see :class:`~prfi_ros.mission.timed.TimedOptions`), from its calibration."""
    from prfi_ros.mission.sitl_calibration import CALIBRATION

    sitl_response(autopilot)  # the name is checked there
    keys = (
        "accel_ff_per_s",
        "speed_margin_mps",
        "reserve_margin_mps",
        "push_per_s",
        "flight_params",
        "ahead_s",
    )
    return {k: CALIBRATION[autopilot][k] for k in keys if k in CALIBRATION[autopilot]}
