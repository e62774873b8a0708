"""The timed mode and the flight parameters, against scripted stand-in peers.

The stand-ins (prfi_ros.mission.testing.ScriptedPeer) hold parameters, accept or refuse
mode changes and report positions for a while and then fall silent (a lost link): no real
part does these on demand. The timed mode against real autopilots is in
test_mission_sitl.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from prfi_ros.mission import (
    MavLink,
    MissionUploader,
    Origin,
    ProtocolSettings,
    StartError,
    build_mission,
    trajectory_from_arrays,
)
from prfi_ros.mission.flight_path import velocity_at
from prfi_ros.mission.params import (
    prepare_vehicle,
    read_param,
    restore_params,
    set_flight_params,
    set_param,
)
from prfi_ros.mission.testing import PX4_PARAMS, PeerScript, ScriptedPeer
from prfi_ros.mission.timed import (
    CORNER_S,
    STALL_S,
    Controller,
    PlanClock,
    TimedOptions,
    VehicleClock,
    clock_lag,
    control_settings,
    fly_timed,
    sample_times,
    velocity_command,
)

ORIGIN = Origin(47.397742, 8.545594, 488.0)
FAST = ProtocolSettings(count_timeout_s=0.2, item_timeout_s=0.1, request_timeout_s=0.5)


def _trajectory(uav=1, end=3.0):
    return trajectory_from_arrays(uav, [0.0, end], [[5, 5, 8], [5, 5 + 2 * end, 10]])


def test_parameters_are_read_set_and_echoed():
    with ScriptedPeer(PeerScript(params={"WPNAV_SPEED_UP": 250.0})) as peer:
        link = MavLink(peer.connection)
        try:
            assert read_param(link, 1, "WPNAV_SPEED_UP").value == 250.0
            assert set_param(link, 1, "WPNAV_SPEED_UP", 310.0).value == pytest.approx(310.0)
            assert peer.params["WPNAV_SPEED_UP"] == pytest.approx(310.0)
        finally:
            link.close()


def test_flight_parameters_are_set_for_the_flight_and_restored_after_it():
    params = dict(PX4_PARAMS) | {"MPC_XY_VEL_P_ACC": 1.8, "MPC_XY_VEL_I_ACC": 0.4}
    with ScriptedPeer(PeerScript(autopilot=12, params=params)) as peer:
        link = MavLink(peer.connection)
        try:
            wanted = {"MPC_XY_VEL_P_ACC": 3.0, "MPC_XY_VEL_I_ACC": 0.4}
            checks = set_flight_params(link, 1, wanted, bytewise=True)
            assert peer.params["MPC_XY_VEL_P_ACC"] == pytest.approx(3.0)
            assert [(c.name, c.before, c.after) for c in checks] == [
                ("MPC_XY_VEL_P_ACC", pytest.approx(1.8), pytest.approx(3.0)),
                ("MPC_XY_VEL_I_ACC", pytest.approx(0.4), pytest.approx(0.4)),  # kept
            ]
            assert restore_params(link, 1, checks, bytewise=True) == []
            assert peer.params["MPC_XY_VEL_P_ACC"] == pytest.approx(1.8)
        finally:
            link.close()


def test_px4_sitl_flies_with_raised_velocity_gains_and_a_push_ardupilot_without():
    px4, copter = control_settings(TimedOptions(), 12), control_settings(TimedOptions(), 3)
    assert px4.flight_params["MPC_XY_VEL_I_ACC"] > 0.4  # PX4's default creeps for seconds
    assert px4.push_per_s > 0 and px4.ahead_s > 0
    assert copter.flight_params == {} and copter.push_per_s == 0 and copter.ahead_s == 0
    assert control_settings(TimedOptions(flight_params={}), 12).flight_params == {}


def _level_leg():
    return trajectory_from_arrays(1, [0.0, 40.0], [[0.0, 0.0, 5.0], [100.0, 0.0, 5.0]])


def test_the_push_keeps_the_velocity_sent_at_the_limit_and_adds_acceleration():
    """A relay behind a leg planned at the limit whose vehicle flies 0.2 m/s below its
    setpoint: the cap adapts above the limit, the velocity sent stays at the limit and the
    excess goes out as a horizontal acceleration along it; without the push, none."""
    path = _level_leg()
    pushed = Controller(path, 2.5, TimedOptions(), speed_margin_mps=0.08, push_per_s=3.0)
    plain = Controller(path, 2.5, TimedOptions(), speed_margin_mps=0.08)
    for k in range(200):
        t = 5.0 + 0.05 * k
        behind = path.position_at(t)[0] - [3.0, 0.0, 0.0]
        for control in (pushed, plain):
            u = control.velocity(t, 0.05, behind, np.array([2.3, 0.0, 0.0]))
            assert np.linalg.norm(u) <= 2.5 + 1e-9
    assert pushed.cap > 2.5
    assert pushed.accel[0] > 0.1 and pushed.accel[1] == pushed.accel[2] == 0.0
    assert plain.cap <= 2.5 and not plain.accel.any()
    # Flying faster than the target on plan: the cap comes down, no push.
    for k in range(200):
        t = 20.0 + 0.05 * k
        pushed.velocity(t, 0.05, path.position_at(t)[0] + [3.0, 0, 0], np.array([2.5, 0, 0]))
    assert pushed.cap < 2.5 and not pushed.accel.any()


def test_a_flown_speed_near_the_limit_stops_the_push_at_once():
    """PX4 SITL flew 2.52 m/s for 2.50 sent as a descent ended under the push: once the
    mean flown speed passes the guard (a quarter of the margin above the target), or one
    sample comes within 0.03 m/s of the limit, the cap is back at the target and no
    acceleration is pushed, in that very period; one sample of jitter above the guard
    does not."""
    path = _level_leg()
    control = Controller(path, 2.5, TimedOptions(), speed_margin_mps=0.08, push_per_s=3.0)
    for k in range(200):  # behind and slow: the cap adapts above the limit, pushing
        t = 5.0 + 0.05 * k
        control.velocity(t, 0.05, path.position_at(t)[0] - [3.0, 0, 0], np.array([2.3, 0, 0]))
    assert control.cap > 2.5 and control.accel[0] > 0.1
    behind = path.position_at(15.0)[0] - [3.0, 0, 0]
    control.velocity(15.0, 0.05, behind, np.array([2.46, 0, 0]))  # one sample: jitter
    assert control.guard == pytest.approx(2.44)
    assert control.cap > 2.5 and control.accel[0] > 0.1
    for k in range(20):  # the mean (0.3 s) passes the guard
        control.velocity(15.05 + 0.05 * k, 0.05, behind, np.array([2.46, 0, 0]))
    assert control.cap <= 2.42 + 1e-9 and not control.accel.any()
    for k in range(200):  # pushing again
        t = 16.0 + 0.05 * k
        control.velocity(t, 0.05, path.position_at(t)[0] - [3.0, 0, 0], np.array([2.3, 0, 0]))
    assert control.cap > 2.5
    u = control.velocity(26.0, 0.05, path.position_at(26.0)[0] - [3.0, 0, 0], [2.48, 0, 0])
    assert control.cap == pytest.approx(2.42) and not control.accel.any()  # one near 2.5
    assert np.linalg.norm(u) == pytest.approx(2.42)  # sent at the target


def test_the_push_stops_before_a_descent_ends():
    """PX4 SITL flew 2.50-2.52 m/s when a 0.1 m/s descent ended under the push: half a
    second before the plan's vertical speed changes, the cap is back at the target and no
    acceleration is pushed, though the flown speed is still low."""
    path = trajectory_from_arrays(
        1, [0.0, 30.0, 60.0], [[0.0, 0.0, 8.0], [74.0, 0.0, 5.0], [149.0, 0.0, 5.0]]
    )
    control = Controller(path, 2.5, TimedOptions(), speed_margin_mps=0.08, push_per_s=3.0)
    for k in range(400):  # behind and slow along the descent: pushing
        t = 5.0 + 0.05 * k
        control.velocity(t, 0.05, path.position_at(t)[0] - [3.0, 0, 0], np.array([2.3, 0, -0.1]))
    assert control.cap > 2.5 and control.accel[0] > 0.1
    t = 29.7  # the descent ends at 30 s
    control.velocity(t, 0.05, path.position_at(t)[0] - [3.0, 0, 0], np.array([2.3, 0, -0.1]))
    assert control.cap <= 2.42 + 1e-9 and not control.accel.any()


def test_the_guard_does_not_zero_the_vertical_command():
    """A cap brought down by the guard below the horizontal speed flown must not cut the
    vertical command to zero (PX4 SITL then jumped to 2.51 m/s): the room beside the
    horizontal speed flown is the limit's."""
    path = _level_leg()
    control = Controller(path, 2.5, TimedOptions(), speed_margin_mps=0.08, push_per_s=3.0)
    t = 10.0
    above = path.position_at(t)[0] + [0.0, 0.0, 0.3]  # 0.3 m high: corrected down
    u = control.velocity(t, 0.05, above, np.array([2.48, 0.0, 0.0]))
    assert control.cap <= 2.42 + 1e-9  # the guard acted (a sample near the limit)
    assert u[2] < -0.2  # still descending to the plan: 1 /s x 0.3 m
    assert np.hypot(2.48, u[2]) <= 2.5 + 1e-9


def _clock(stamps):
    clock = VehicleClock()
    for boot, received in stamps:
        clock.sample_time(boot, received)
    return clock


def test_the_plan_clock_is_the_slowest_relay_s_own_and_a_lost_one_does_not_hold_it():
    """Relay 1's clock stands still for 1 s at our 10 s (its simulator stalled), relay 2's
    runs on: the plan waits for relay 1 (at most STALL_S past its last stamp). Relay 2 then
    falls silent for longer than the link-loss time while relay 1 reports: the plan no
    longer waits for it, and when it reports again it is tied to the plan where it is."""
    one = [(b, 1000.0 + b + (1.0 if b >= 10.0 else 0.0)) for b in np.arange(0.0, 10.0, 0.05)]
    two = [(b, 1000.0 + b) for b in np.arange(0.0, 10.0, 0.05)]
    clocks = [_clock(one), _clock(two)]
    plan = PlanClock(clocks, t0=1000.0, drop_s=2.5)
    plan.start(1000.0 + 9.96)
    assert plan.at(1000.0 + 9.97) == pytest.approx(9.97, abs=0.02)
    assert plan.at(1000.0 + 10.9) == pytest.approx(9.95 + STALL_S, abs=0.02)  # waits
    for b in np.arange(10.0, 13.0, 0.05):  # relay 1 again (1 s behind); relay 2 silent
        clocks[0].sample_time(b, 1001.0 + b)
    assert plan.at(1014.0) == pytest.approx(13.0, abs=0.02)  # relay 1's own clock
    assert plan.at(1014.0) < 1014.0 - 1000.0 - 0.9
    for b in np.arange(12.0, 13.0, 0.05):  # relay 1 on; relay 2 back after 4 s of silence
        clocks[0].sample_time(b + 1.0, 1002.0 + b)
        clocks[1].sample_time(b + 2.0, 1002.0 + b)
    assert plan.at(1014.96) == pytest.approx(13.95, abs=0.06)  # not held back by relay 2


def test_the_plan_waits_for_relays_whose_simulators_stall():
    """Both stand-ins stall for 1.5 s one second into the flight (no positions, their
    boot clocks stand still, as PX4 SIH short of CPU): on the vehicles' clock the plan
    stands still meanwhile and the flight ends 1.5 s later on ours; on our clock
    (``vehicle_clock=False``, the old behaviour) it runs on."""
    for vehicle_clock, behind in ((True, 1.5), (False, 0.0)):
        scripts = [PeerScript(position_for_s=30.0, clock_stall=(1.0, 1.5)) for _ in (1, 2)]
        peers, ups, trajs, missions = _fleet(scripts)
        try:
            opts = TimedOptions(after_end_s=1.0, vehicle_clock=vehicle_clock)
            report = fly_timed(ups, missions, trajs, options=opts)
            assert not report.fallbacks
            wall, plan = report.plan_clock[:, 0], report.plan_clock[:, 1]
            assert wall[-1] - plan[-1] == pytest.approx(behind, abs=0.35)
            assert plan[-1] == pytest.approx(4.0, abs=0.1)  # the path's end + after_end_s
            during = plan[(wall > 1.4) & (wall < 2.3)]
            assert np.ptp(during) < (0.4 if vehicle_clock else 10.0)
            for t in report.plan_t if vehicle_clock else []:  # on the clock it followed
                assert t[-1] == pytest.approx(plan[-1], abs=0.15)
        finally:
            _close(peers, ups)


def test_ahead_follows_the_plan_that_far_ahead_of_its_clock():
    path = _level_leg()
    control = Controller(path, 3.0, TimedOptions(ahead_s=0.8))  # the cap does not bite
    at = path.position_at(10.8)[0]  # where the plan is 0.8 s later: no correction
    u = control.velocity(10.0, 0.05, at, np.array([2.5, 0.0, 0.0]))
    np.testing.assert_allclose(u, [2.5, 0.0, 0.0], atol=1e-9)
    assert control.lead_total_s == pytest.approx(0.8)


def test_a_plan_below_the_target_speed_is_followed_on_time_without_the_push():
    """The calibration's ahead_s and push serve a leg planned at the limit; a plan with a
    speed reserve (here 2.5 m/s against a 3 m/s limit) is followed on time, unpushed,
    unless the options ask for them."""
    path = _level_leg()  # 2.5 m/s
    cal = {"ahead_s": 0.8, "push_per_s": 3.0, "speed_margin_mps": 0.08}
    at_the_limit = Controller(path, 2.5, TimedOptions(), **cal)
    reserved = Controller(path, 3.0, TimedOptions(), **cal)
    asked = Controller(path, 3.0, TimedOptions(ahead_s=0.8, push_per_s=3.0), **cal)
    assert (at_the_limit.ahead_s, reserved.ahead_s, asked.ahead_s) == (0.8, 0.0, 0.8)
    assert (at_the_limit.push_per_s, reserved.push_per_s, asked.push_per_s) == (3.0, 0.0, 3.0)
    at = path.position_at(10.0)[0]
    u = reserved.velocity(10.0, 0.05, at, np.array([2.5, 0.0, 0.0]))
    np.testing.assert_allclose(u, [2.5, 0.0, 0.0], atol=1e-9)


def test_a_plan_far_enough_below_the_limit_is_flown_with_the_reserve_margin():
    """PX4's calibration: a plan 0.15 m/s or more below the limit is flown 0.15 m/s below
    it (no push, not ahead); a plan closer to the limit as one at the limit."""
    cal = {"ahead_s": 0.8, "push_per_s": 3.0, "speed_margin_mps": 0.08}
    kept = Controller(_level_leg(), 2.7, TimedOptions(), **cal, reserve_margin_mps=0.15)
    close = Controller(_level_leg(), 2.6, TimedOptions(), **cal, reserve_margin_mps=0.15)
    assert kept.reserved and kept.target == pytest.approx(2.55)
    assert (kept.push_per_s, kept.ahead_s) == (0.0, 0.0)
    assert not close.reserved and close.target == pytest.approx(2.52)
    assert (close.push_per_s, close.ahead_s) == (3.0, 0.8)
    px4 = control_settings(TimedOptions(), 12)
    assert (px4.speed_margin_mps, px4.reserve_margin_mps) == (0.08, 0.15)
    assert control_settings(TimedOptions(speed_margin_mps=0.1), 12).reserve_margin_mps == 0.1


def test_a_plan_with_a_speed_reserve_is_not_caught_up_with_at_a_corner():
    """A relay 3 m behind a 2.5 m/s plan with a 3 m/s limit catches up on the straight
    (above the plan's speed) but within CORNER_S of the corner is sent no more than the
    plan's own speed (a vehicle overshoots a command that turns)."""
    path = trajectory_from_arrays(1, [0.0, 20.0, 40.0], [[0, 0, 5], [50, 0, 5], [50, 50, 5]])
    control = Controller(path, 3.0, TimedOptions(), speed_margin_mps=0.08)
    assert control.reserved
    sent = []
    for k in range(400):
        t = 10.0 + 0.05 * k
        behind = path.position_at(max(t - 1.2, 0.0))[0]
        flown = velocity_at(path, t - 1.2)[0] * max(control.cap - 0.2, 0.0) / 2.5
        sent.append((t, float(np.linalg.norm(control.velocity(t, 0.05, behind, flown)))))
    sent = np.array(sent)
    straight = sent[(sent[:, 0] > 12) & (sent[:, 0] < 19)]
    corner = sent[np.abs(sent[:, 0] - 20.0) < CORNER_S]
    assert straight[:, 1].max() > 2.6
    assert corner[:, 1].max() <= 2.5 + 1e-9


def test_px4_gets_the_mission_s_vertical_speeds_and_a_low_take_off_is_refused():
    mission = build_mission(_trajectory(), ORIGIN, "px4")
    with ScriptedPeer(PeerScript(autopilot=12, params=dict(PX4_PARAMS))) as peer:
        link = MavLink(peer.connection)
        try:
            checks = {c.name: c for c in prepare_vehicle(link, 1, 12, mission)}
            assert peer.params["MPC_Z_V_AUTO_UP"] == pytest.approx(mission.climb_speed_mps)
            assert checks["MPC_Z_V_AUTO_UP"].before == 3.0
            assert checks["MPC_XY_VEL_MAX"].after == 12.0  # high enough: kept
            assert "kept" in checks["MPC_XY_CRUISE"].describe()
            peer.params["MIS_TAKEOFF_ALT"] = 9.0  # above the 8 m hold
            with pytest.raises(StartError) as err:
                prepare_vehicle(link, 1, 12, mission)
            assert err.value.field == "takeoff_alt_m"
            assert "MIS_TAKEOFF_ALT 9 m" in err.value.message
        finally:
            link.close()


def test_ardupilot_climb_speed_is_raised_when_too_low():
    traj = trajectory_from_arrays(1, [0.0, 10.0], [[0, 0, 5], [0, 0, 35]])  # 3 m/s up
    mission = build_mission(traj, ORIGIN, "ardupilot")
    params = {
        "WPNAV_SPEED_UP": 250.0,
        "WPNAV_SPEED_DN": 150.0,
        "WPNAV_SPEED": 500.0,
        "WPNAV_ACCEL": 250.0,
        "WPNAV_JERK": 1.0,
    }
    with ScriptedPeer(PeerScript(autopilot=3, params=params)) as peer:
        link = MavLink(peer.connection)
        try:
            prepare_vehicle(link, 1, 3, mission)
            assert peer.params["WPNAV_SPEED_UP"] == pytest.approx(300.0, abs=0.1)
            assert peer.params["WPNAV_SPEED_DN"] == 150.0  # enough: kept
        finally:
            link.close()


def test_the_velocity_command_closes_the_gap_and_never_exceeds_the_cap():
    plan_v = np.array([2.0, 0.0, 0.0])
    behind = velocity_command(np.zeros(3), plan_v, np.array([-1.0, 0, 0]), 1.0, 10.0)
    np.testing.assert_allclose(behind, [3.0, 0, 0])
    capped = velocity_command(np.zeros(3), plan_v, np.array([-5.0, -5, 0]), 1.0, 2.4)
    assert np.linalg.norm(capped) == pytest.approx(2.4)
    np.testing.assert_allclose(velocity_command(np.zeros(3), plan_v, None, 1.0, 2.4), plan_v)


def _fleet(scripts):
    peers = [ScriptedPeer(s, system_id=k) for k, s in enumerate(scripts, start=1)]
    ups = [
        MissionUploader(p.connection, p.system_id, uav=k, settings=FAST)
        for k, p in enumerate(peers, start=1)
    ]
    trajs = [_trajectory(k) for k in (1, 2)]
    missions = [build_mission(t, ORIGIN, "ardupilot") for t in trajs]
    for up, m in zip(ups, missions, strict=True):
        up.upload(m)
    return peers, ups, trajs, missions


def _close(peers, ups):
    for up in ups:
        up.close()
    for p in peers:
        p.close()


def test_a_silent_relay_falls_back_to_its_mission():
    """UAV 2 reports its position for 0.5 s after the switch, then falls silent: it is put
    back on its mission (MISSION_SET_CURRENT to the next corner, AUTO); UAV 1 keeps
    reporting and stays in the timed mode until the end, then both are handed to AUTO."""
    scripts = [PeerScript(position_for_s=30.0), PeerScript(position_for_s=0.5)]
    peers, ups, trajs, missions = _fleet(scripts)
    try:
        report = fly_timed(ups, missions, trajs, options=TimedOptions(after_end_s=1.0))
        assert sorted(report.fallbacks) == [2]
        assert report.fallbacks[2][0] > 1.0  # plan time when UAV 2 fell back
        modes = [[m[1] for m in p.modes] for p in peers]
        assert modes[0] == [4.0, 3.0]  # GUIDED for the flight, then AUTO at the end
        assert modes[1][0] == 4.0 and modes[1].count(3.0) >= 2  # fell back, then the end
        last = missions[1].count - 1  # the final loiter: the next corner after the release
        assert peers[1].set_current[0][1] == last
        assert len(report.recordings[0].t) > 20  # UAV 1 reported about 20 times a second
        assert report.worst_send_lag_s < 0.5  # never blocked (a loaded machine: 0.2 s seen)
    finally:
        _close(peers, ups)


def test_a_take_off_that_stalls_near_the_ground_is_sent_on_to_its_hold(monkeypatch):
    """UAV 2's take-off stays at 0.3 m (as PX4 SITL's did in 2 of 7 starts): after the
    stall time it is sent on to its hold item (MISSION_SET_CURRENT) and counts as holding
    once it reports the hold's height; without that it would time out at the ground."""
    import prfi_ros.mission.start as start

    monkeypatch.setattr(start, "TAKEOFF_STALL_S", 1.0)
    scripts = [PeerScript(), PeerScript(takeoff_s=None, takeoff_height_m=0.3)]
    peers, ups, _, missions = _fleet(scripts)
    said = []
    try:
        report = start.start_missions(
            ups,
            missions,
            release=False,
            hold_timeout_s=6.0,
            on_status=lambda uav, text: said.append((uav, text)),
        )
        assert sorted(report.holding_s) == [1, 2]
        assert report.holding_s[2] > 1.0  # only after the stall time
        assert [seq for _, seq in peers[1].set_current] == [missions[1].hold_seq]
        assert any(u == 2 and "take-off stalled at 0.3 m" in t for u, t in said)
        assert peers[0].set_current == []  # UAV 1 took off by itself
    finally:
        _close(peers, ups)


def test_the_timed_mode_flies_a_stalled_take_off_up_itself_bounded(monkeypatch):
    """In the timed mode a take-off that stalls near the ground (PX4 SITL: the hold item
    did not lift it either) is left to the streamed mode: the relay is switched to it and
    streamed its hold point; a stand-in that never gets there ends the start, bounded,
    naming it, with every relay back on its mission."""
    import prfi_ros.mission.start as start
    import prfi_ros.mission.timed as timed

    monkeypatch.setattr(start, "TAKEOFF_STALL_S", 1.0)
    monkeypatch.setattr(timed, "CLIMB_TIMEOUT_S", 1.5)
    scripts = [
        PeerScript(position_for_s=30.0),
        PeerScript(takeoff_s=None, takeoff_height_m=0.3, position_for_s=30.0),
    ]
    peers, ups, trajs, missions = _fleet(scripts)
    said = []
    try:
        with pytest.raises(StartError) as err:
            fly_timed(ups, missions, trajs, on_status=lambda u, t: said.append((u, t)))
        assert "UAV 2's take-off stalled" in err.value.message
        assert any(u == 2 and "the timed mode flies it up" in t for u, t in said)
        assert peers[1].set_current == []  # not sent on to the hold item
        assert [m[1] for m in peers[1].modes] == [4.0, 3.0]  # streamed, then back to AUTO
        assert len(peers[1].velocity_targets) > 10  # streamed its hold point meanwhile
    finally:
        _close(peers, ups)


def test_a_refused_mode_change_says_why_and_puts_every_relay_back_on_its_hold():
    scripts = [
        PeerScript(),
        PeerScript(mode_result=4, refusal_text="Mode change to GUIDED failed: requires position"),
    ]
    peers, ups, trajs, missions = _fleet(scripts)
    try:
        with pytest.raises(StartError) as err:
            fly_timed(ups, missions, trajs)
        assert err.value.field == "uav2"
        assert "refused GUIDED mode" in err.value.message
        assert "Mode change to GUIDED failed: requires position" in err.value.message
        assert err.value.started == (1, 2)
        assert [m[1] for m in peers[0].modes] == [4.0, 3.0]  # GUIDED, then back to AUTO
    finally:
        _close(peers, ups)


def test_samples_are_timed_by_the_vehicle_clock_not_by_when_they_were_read():
    """A busy receiver reads position reports late and in bursts; the vehicle's boot-time
    stamps give when they were taken, even on a vehicle clock that runs slow."""
    rng = np.random.default_rng(5)
    boot = np.arange(0.0, 30.0, 0.05)
    taken = 1000.0 + boot * 1.02  # our clock: the vehicle's runs 2 % slow (0.6 s in 30 s)
    delay = rng.exponential(0.15, len(boot))
    delay[::20] = 0.002  # now and then one comes through at once
    received = np.maximum.accumulate(taken + delay)  # read in order, in bursts
    got = sample_times(received, boot)
    assert np.abs(got - taken).max() < 0.1
    assert np.abs(received - taken).max() > 0.4  # what the receive times alone would say
    assert clock_lag(np.stack([received, boot], axis=1)) == pytest.approx(0.6 - 0.0, abs=0.1)
    # A simulator that stalls 3 s at its 10 s: the samples after it are not timed by the
    # offsets from before it.
    stalled = 1000.0 + boot + np.where(boot >= 10.0, 3.0, 0.0)
    got = sample_times(stalled + rng.exponential(0.02, len(boot)), boot)
    assert np.abs(got - stalled).max() < 0.1
    clock = VehicleClock()
    online = np.array([clock.sample_time(b, r) for b, r in zip(boot, received, strict=True)])
    assert np.abs(online - taken)[100:].max() < 0.15  # after the first 5 s window
