"""The vehicle response model, its fit, and the timed mode's controller flown against it.

The model stands in for a vehicle's velocity control (there is no autopilot in a unit
test); its parameters for ArduCopter and PX4 are fitted to SITL recordings
(prfi_ros/mission/sitl_calibration.py), and a stored part of those recordings (test/data:
the commands the timed mode sent and the velocities and positions the SITL vehicle
reported) checks that the fitted model predicts the real flight.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from prfi_ros.mission import MissionConfigError, trajectory_from_arrays
from prfi_ros.mission.replay import replay_timed
from prfi_ros.mission.response import (
    VehicleResponse,
    fit_response,
    simulate_velocity,
    sitl_control,
    sitl_response,
)
from prfi_ros.mission.timed import TimedOptions

DATA = Path(__file__).parent / "data"
#: What the stored flights were flown with (acceleration feed-forward, 1/s) and how well the
#: fitted model must predict them: velocity RMS (m/s), largest position error (m). PX4's
#: recording has simulator stalls (its clock fell 0.9 s behind) that the model has not.
STORED = {"ardupilot": (0.0, 0.06, 1.0), "px4": (0.725, 0.12, 6.0)}


def _steps() -> tuple[np.ndarray, np.ndarray]:
    """Commands at 20 Hz: hover, 2.5 m/s east, a turn north while climbing, stop."""
    t = np.arange(0.0, 20.0, 0.05)
    v = np.zeros((len(t), 3))
    v[(t >= 1) & (t < 8)] = [2.5, 0.0, 0.0]
    v[(t >= 8) & (t < 15)] = [0.0, 2.3, 1.0]
    return t, v


def test_the_model_lags_and_limits_acceleration_without_overshoot():
    t, v = _steps()
    model = VehicleResponse(delay_s=0.2, p_per_s=2.0, i_per_s2=0.0, accel_mps2=2.0)
    flown = simulate_velocity(model, t, v, t)
    assert np.all(flown[t <= 1.2, 0] == 0.0)  # nothing before the delay has passed
    rate = np.diff(flown[:, 0]) / 0.05
    assert rate.max() <= 2.0 + 1e-6  # the acceleration limit
    assert flown[:, 0].max() <= 2.5 + 1e-9  # never above the command
    assert flown[t > 6, 0][0] == pytest.approx(2.5, abs=0.01)
    # Against drag the integral makes it creep up to the command (PX4 SITL does so).
    creeping = simulate_velocity(VehicleResponse(drag_per_s=1.0, accel_mps2=10.0), t, v, t)
    assert creeping[np.searchsorted(t, 1.6), 0] < 2.0
    assert creeping[np.searchsorted(t, 7.9), 0] == pytest.approx(2.5, abs=0.1)


def test_the_fit_of_a_known_vehicle_predicts_it():
    t, v = _steps()
    truth = VehicleResponse(0.15, 2.0, 0.4, 1.0, 6.0, 0.6)  # PX4-like: a slow creep
    rng = np.random.default_rng(3)
    flown = simulate_velocity(truth, t, v, t) + rng.normal(0, 0.02, (len(t), 3))
    fitted, rms = fit_response([(t, v, t, flown)])
    assert rms < 0.03
    assert fitted.delay_s == pytest.approx(truth.delay_s, abs=0.05)
    # What matters: it predicts the vehicle under commands it was not fitted to.
    t2 = np.arange(0.0, 30.0, 0.05)
    v2 = np.zeros((len(t2), 3))
    v2[(t2 >= 2) & (t2 < 12)] = [1.0, -1.5, -0.5]
    v2[(t2 >= 12) & (t2 < 25)] = [0.5, 0.5, 0.3]  # steps no larger than fitted to
    gap = simulate_velocity(fitted, t2, v2, t2) - simulate_velocity(truth, t2, v2, t2)
    assert np.abs(gap).max() < 0.1
    assert np.sqrt(np.mean(gap**2)) < 0.02


def test_unknown_autopilot_names_the_field():
    with pytest.raises(MissionConfigError) as err:
        sitl_response("inav")
    assert err.value.field == "autopilot"


def _demo_like_path():
    """UAV 2 of the demo plan above the 5 m safe height: 2.33 m/s, then 2.5 m/s climbing,
    then 2.5 m/s level after a turn."""
    return trajectory_from_arrays(
        2,
        [0.0, 5.53, 19.36, 36.36],
        [[5.0, 5.0, 5.0], [5.95, 17.86, 5.0], [8.33, 50.0, 17.5], [0.0, 91.67, 17.5]],
    )


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_with_its_calibrated_settings_the_controller_keeps_the_plan(autopilot):
    """Against the fitted SITL response, the timed mode as it flies that autopilot (the
    plan's velocity commanded ahead by the vehicle's mean delay; on PX4 also the push of a
    slow velocity loop and the plan followed 0.8 s ahead) keeps the relay much nearer the
    plan than the plain command, within the 3 m target, never above the limit."""
    path = _demo_like_path()
    model = sitl_response(autopilot)
    cal = sitl_control(autopilot)
    plain = replay_timed(path, model, TimedOptions(lead_s=0.0, accel_ff_per_s=0.0), limit_mps=2.5)
    tuned = replay_timed(
        path,
        model,
        TimedOptions(lead_s=None, accel_ff_per_s=None, ahead_s=cal.get("ahead_s", 0.0)),
        limit_mps=2.5,
        accel_ff_per_s=cal["accel_ff_per_s"],
        push_per_s=cal["push_per_s"],
        speed_margin_mps=cal["speed_margin_mps"],
    )

    def worst(flight):
        on = flight.t >= 0
        return float(np.linalg.norm(path.position_at(flight.t[on]) - flight.xyz[on], axis=1).max())

    # PX4's worst is the 0.8 s it follows ahead at the start (about 2 m), by design.
    assert worst(tuned) < (0.7 if autopilot == "ardupilot" else 0.9) * worst(plain)
    assert worst(tuned) < 3.0
    assert np.linalg.norm(tuned.velocity, axis=1).max() <= 2.5
    np.testing.assert_allclose(tuned.xyz[-1], path.xyz[-1], atol=0.5)  # 3 s after the end


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_a_plan_with_a_speed_reserve_is_flown_within_its_reserve_margin(autopilot):
    """The demo-like path planned 0.25 m/s below a 2.5 m/s limit (its times scaled), flown
    with the autopilot's calibration against its fitted response: within 1.5 m of the plan
    throughout, never faster than the limit less the calibration's reserve margin, at the
    plan's end 3 s after it."""
    at_the_limit = _demo_like_path()
    path = trajectory_from_arrays(2, at_the_limit.t * 2.5 / 2.25, at_the_limit.xyz)
    cal = sitl_control(autopilot)
    flight = replay_timed(
        path,
        sitl_response(autopilot),
        TimedOptions(lead_s=None, accel_ff_per_s=None),
        limit_mps=2.5,
        accel_ff_per_s=cal["accel_ff_per_s"],
        push_per_s=cal["push_per_s"],
        speed_margin_mps=cal["speed_margin_mps"],
        reserve_margin_mps=cal["reserve_margin_mps"],
    )
    on = flight.t >= 0
    worst = np.linalg.norm(path.position_at(flight.t[on]) - flight.xyz[on], axis=1).max()
    assert worst < 1.5
    assert np.linalg.norm(flight.velocity, axis=1).max() <= 2.5 - cal["reserve_margin_mps"]
    np.testing.assert_allclose(flight.xyz[-1], path.xyz[-1], atol=0.5)


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_the_fitted_model_predicts_a_stored_sitl_flight(autopilot):
    """UAV 2's commands from a SITL timed flight of the demo plan, flown open loop through
    the fitted model from the recorded start, give the recorded velocities and positions."""
    ff, velocity_rms, position_max = STORED[autopilot]
    rec = np.load(DATA / f"sitl_timed_{autopilot}_uav2.npz")
    cmd, t, xyz, v = (rec[k].astype(float) for k in ("cmd", "t", "xyz", "v"))
    keep = (t >= cmd[0, 0]) & (t <= cmd[-1, 0])
    t, xyz, v = t[keep], xyz[keep], v[keep]
    model = sitl_response(autopilot)
    flown = simulate_velocity(model, cmd[:, 0], cmd[:, 1:], t, v0=v[0], ff=ff)
    assert np.sqrt(np.mean((flown - v) ** 2)) < velocity_rms
    steps = np.diff(t)[:, None]
    pos = xyz[0] + np.vstack([np.zeros(3), np.cumsum(0.5 * (flown[1:] + flown[:-1]) * steps, 0)])
    assert np.linalg.norm(pos - xyz, axis=1).max() < position_max
    # A model that does not lag (the command flown at once) predicts it worse.
    instant = simulate_velocity(
        VehicleResponse(0.0, 50.0, 0.0, 0.0, 1e3, 0.01), cmd[:, 0], cmd[:, 1:], t, v0=v[0]
    )
    assert np.sqrt(np.mean((instant - v) ** 2)) > np.sqrt(np.mean((flown - v) ** 2))
