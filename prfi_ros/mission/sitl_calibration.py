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
            "delay_s": 0.264,
            "p_per_s": 2.828,
            "i_per_s2": 0.0,
            "drag_per_s": 0.026,
            "accel_mps2": 1.934,
            "tau_z_s": 0.579,
        },
        "accel_ff_per_s": 0.0,
        "speed_margin_mps": 0.03,
        "reserve_margin_mps": 0.03,
        "push_per_s": 0.0,
        "flight_params": {},
        "vehicle": "ArduCopter 4.7.0-dev SITL (ArduPilot 90700977c5), GUIDED, WPNAV_ACCEL 250",
        "measured": "2026-12-17, demo plan, timed mode with lead, load average 18-21 on 2 cores, "
        "vehicle clocks 0.02 s behind real time over the flight",
        "prediction": "velocity RMS 0.044 / 0.024 m/s, position max 0.78 / 0.70 m (UAV 1 / 2)",
        "test_data": "test/data/sitl_timed_ardupilot_uav2.npz",
    },
    "px4": {
        "response": {
            "delay_s": 0.073,
            "p_per_s": 2.414,
            "i_per_s2": 0.930,
            "drag_per_s": 0.991,
            "accel_mps2": 3.728,
            "tau_z_s": 0.168,
        },
        # How the timed mode flies it (2026-12-20, demo plan, load 7-9; docs/MISSION.md): its
        # horizontal velocity-loop gains raised for the flight (the defaults creep up to a
        # command for seconds against SIH's drag), no drag feed-forward (0.5-0.725 /s flew
        # 2.52-2.64 m/s), 0.08 m/s below the limit (sample noise), the excess of the adapted
        # cap over the limit sent as acceleration (3 /s), the plan followed 0.8 s ahead.
        # The response above is still the fit to the default gains (its mean delay, 1.29 s
        # with no feed-forward, is the lead these settings were measured with).
        # A plan with a speed reserve (its fastest leg at least 0.15 m/s below the limit)
        # is flown 0.15 m/s below the limit, without push or ahead: saturated at a cap
        # 0.08 below, PX4 SIH's 3-D speed wobbled 0.10-0.14 m/s above it on climbing legs
        # (it climbs 0.1-0.2 m/s faster than commanded); 2026-12-20 night, load 1-4.
        "accel_ff_per_s": 0.0,
        "speed_margin_mps": 0.08,
        "reserve_margin_mps": 0.15,
        "push_per_s": 3.0,
        "ahead_s": 0.8,
        "flight_params": {"MPC_XY_VEL_P_ACC": 3.0, "MPC_XY_VEL_I_ACC": 3.0},
        "vehicle": "PX4 v1.15.2 SITL (SIH quad), OFFBOARD, default MPC_XY_VEL_P/I_ACC 1.8/0.4",
        "measured": "2026-12-17, demo plan, timed mode with lead and a 0.725 /s feed-forward, "
        "load average 18-21 on 2 cores, vehicle clocks 0.55 / 0.90 s behind real time over the "
        "flight and position reports up to 0.9 s apart (the simulator short of CPU)",
        "prediction": "velocity RMS 0.104 / 0.082 m/s, position max 7.8 / 5.3 m (UAV 1 / 2): "
        "the stalls are not in the model",
        "test_data": "test/data/sitl_timed_px4_uav2.npz",
    },
}
