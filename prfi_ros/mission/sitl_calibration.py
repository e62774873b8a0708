"""How ArduCopter and PX4 SITL vehicles answer the timed mode's velocity commands: fitted.

Each entry is a :class:`~prfi_ros.mission.response.VehicleResponse` fitted with
``benchmarks/fit_response.py`` to a timed flight of the demo plan
(``benchmarks/sitl_flight.py --timed --json``), the acceleration feed-forward the timed
mode sends that autopilot (1/s, times the commanded velocity), and where and how it was
measured, with how well the fitted model predicts the flight (the commands sent, flown
open loop through the model from the recorded start, against the recorded velocities and
positions).
"""

from __future__ import annotations

CALIBRATION: dict[str, dict] = {
    "ardupilot": {
        "response": {
            "delay_s": 0.301,
            "p_per_s": 2.531,
            "i_per_s2": 0.0,
            "drag_per_s": 0.023,
            "accel_mps2": 2.144,
            "tau_z_s": 0.757,
        },
        "accel_ff_per_s": 0.0,
        "vehicle": "ArduCopter 4.7.0-dev SITL (ArduPilot 90700977c5), GUIDED, WPNAV_ACCEL 250",
        "measured": "2026-12-17, demo plan, timed mode without lead, load average 18-21 on 2 cores",
        "prediction": "velocity RMS 0.070 m/s",
    },
    "px4": {
        "response": {
            "delay_s": 0.075,
            "p_per_s": 1.611,
            "i_per_s2": 0.238,
            "drag_per_s": 0.725,
            "accel_mps2": 8.356,
            "tau_z_s": 0.260,
        },
        "accel_ff_per_s": 0.725,
        "vehicle": "PX4 v1.15.2 SITL (SIH quad), OFFBOARD, default MPC_XY_VEL_P/I_ACC 1.8/0.4",
        "measured": "2026-12-17, demo plan, timed mode without lead, load average 18-21 on 2 cores",
        "prediction": "velocity RMS 0.098 m/s",
    },
}
