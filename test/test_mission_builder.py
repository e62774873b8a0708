"""Missions built from trajectories: profile rules, timing, and the point-mass replay."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from prfi_ros.mission import (
    MissionConfigError,
    MissionOptions,
    Origin,
    PlanFileError,
    build_mission,
    build_missions,
    global_to_enu,
    max_deviation,
    parse_plan,
    replay_mission,
    trajectory_from_arrays,
)
from prfi_ros.mission.flight_path import flight_path
from prfi_ros.mission.items import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_LOITER_UNLIM,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
)
from prfi_ros.mission.testing import demo_plan

ORIGIN = Origin(47.397742, 8.545594, 488.0)
PROFILES = ("px4", "ardupilot")


@pytest.fixture(scope="module")
def plan():
    return parse_plan(demo_plan())


@pytest.mark.parametrize("autopilot", PROFILES)
def test_items_follow_the_profile(plan, autopilot):
    for mission in build_missions(plan, ORIGIN, autopilot):
        items = mission.items
        assert [it.seq for it in items] == list(range(len(items)))
        first = 0
        if autopilot == "ardupilot":
            home = items[0]
            assert (home.command, home.frame) == (MAV_CMD_NAV_WAYPOINT, 0)
            assert home.z == pytest.approx(ORIGIN.alt_m)
            first = 1
        assert items[first].command == MAV_CMD_NAV_TAKEOFF
        # The hold at the safe take-off height, straight above the take-off point.
        hold = items[first + 1]
        assert mission.hold_seq == first + 1 and hold.command == MAV_CMD_NAV_LOITER_UNLIM
        assert (hold.x, hold.y, hold.z) == (items[first].x, items[first].y, items[first].z)
        assert hold.z == pytest.approx(5.0)
        assert items[-1].command == MAV_CMD_NAV_LOITER_UNLIM
        kinds = {1, 2, 3} if autopilot == "ardupilot" else {1}
        for it in items[first:]:
            if it.command == MAV_CMD_DO_CHANGE_SPEED:
                assert it.frame == 2 and it.param1 in kinds and it.param2 > 0
            else:
                assert it.frame == 6
                assert math.isnan(it.param4) if autopilot == "px4" else it.param4 == 0
        radii = {it.param2 for it in items[first:] if it.command == MAV_CMD_NAV_WAYPOINT}
        assert radii == ({1.0} if autopilot == "px4" else {0.0})
        holds = [it.param1 for it in items if it.command == MAV_CMD_NAV_WAYPOINT][first:]
        if autopilot == "ardupilot":
            assert all(h == int(h) for h in holds)  # ArduCopter keeps whole seconds


@pytest.mark.parametrize("autopilot", PROFILES)
def test_speed_is_commanded_only_where_it_changes(plan, autopilot):
    for mission in build_missions(plan, ORIGIN, autopilot):
        changes = [it for it in mission.items if it.command == MAV_CMD_DO_CHANGE_SPEED]
        assert changes, "a mission needs at least one speed"
        for kind in (1, 2, 3):
            speeds = [it.param2 for it in changes if it.param1 == kind]
            assert all(abs(a - b) > 0.01 for a, b in itertools.pairwise(speeds))
        # Never faster than the plan's fastest leg of this UAV (horizontal speeds are
        # commanded, so they are at most the 3-D speed).
        traj = plan.trajectories[mission.uav - 1]
        fastest = max(np.linalg.norm(np.diff(traj.xyz, axis=0), axis=1) / np.diff(traj.t))
        assert max(it.param2 for it in changes) <= fastest + 1e-3
        assert mission.speed_limit_mps == pytest.approx(fastest)


def test_climbing_legs_get_a_climb_speed_on_ardupilot_only(plan):
    """DO_CHANGE_SPEED is horizontal on both autopilots: ArduPilot also gets the climb speed
    (type 2) so the 3-D speed is the plan's; PX4's is its parameter (Mission.climb_speed_mps)."""
    ardu = build_missions(plan, ORIGIN, "ardupilot")[1]
    px4 = build_missions(plan, ORIGIN, "px4")[1]
    assert any(it.param1 == 2 for it in ardu.items if it.command == MAV_CMD_DO_CHANGE_SPEED)
    assert not any(it.param1 != 1 for it in px4.items if it.command == MAV_CMD_DO_CHANGE_SPEED)
    # UAV 2's fastest climb: 8.75 m in 9.5 s (t 15.4 -> 24.9), the first leg is floored.
    traj = plan.trajectories[1]
    rates = np.diff(traj.xyz[:, 2]) / np.diff(traj.t)
    assert px4.climb_speed_mps == pytest.approx(max(rates.max(), 0.5))


def test_corner_waypoints_only_by_default(plan):
    """One waypoint per corner of the flown path (waypoints a metre or two apart make
    jerk-limited autopilots crawl); resample_s > 0 adds uniform samples."""
    m2 = build_missions(plan, ORIGIN, "px4")[1]
    path = flight_path(plan.trajectories[1])
    positions = [it for it in m2.items if it.command in (MAV_CMD_NAV_WAYPOINT,)]
    # corners of the flown path: all its breakpoints but the first (the hold) and the last
    # (the final loiter)
    assert len(positions) == len(path.t) - 2
    resampled = build_missions(plan, ORIGIN, "px4", resample_s=1.0)[1]
    assert resampled.count > m2.count + 20


@pytest.mark.parametrize("autopilot", PROFILES)
def test_replay_flies_the_plan_s_3d_speed(plan, autopilot):
    """Horizontal and vertical speeds together give the plan's 3-D speed on each leg (on
    ArduPilot a hold rounded down to whole seconds puts the next leg up to 0.5 m early)."""
    tolerance = 0.05 if autopilot == "px4" else 0.5
    for mission in build_missions(plan, ORIGIN, autopilot):
        path = flight_path(plan.trajectories[mission.uav - 1])
        track = replay_mission(mission)
        gap, when = max_deviation(path, track)
        assert gap < tolerance, f"UAV {mission.uav}: {gap:.3f} m off at {when:.2f} s"


def test_a_taller_safe_height_raises_the_take_off_and_the_path(plan):
    m1 = build_missions(plan, ORIGIN, "px4", options=MissionOptions(takeoff_alt_m=8.0))[0]
    assert m1.items[0].z == pytest.approx(8.0) and m1.takeoff_alt_m == pytest.approx(8.0)
    track = replay_mission(m1)
    assert track.xyz[:, 2].min() >= 8.0 - 1e-3
    with pytest.raises(MissionConfigError) as err:
        MissionOptions(takeoff_alt_m=0.5)
    assert err.value.field == "takeoff_alt_m"
    with pytest.raises(MissionConfigError) as err:
        MissionOptions(resample_s=-1)
    assert err.value.field == "resample_s"


def test_the_mission_ends_holding_the_final_relay_position(plan):
    for mission in build_missions(plan, ORIGIN, "px4"):
        last = mission.items[-1]
        x, y, z = global_to_enu([last.x], [last.y], [last.z], ORIGIN)
        final = plan.trajectories[mission.uav - 1].xyz[-1]
        assert np.hypot(x[0] - final[0], y[0] - final[1]) < 0.02 and z[0] == pytest.approx(
            final[2], abs=1e-4
        )
        assert not any(it.command == 20 for it in mission.items)  # no RETURN_TO_LAUNCH


def test_waits_become_holds_and_the_ground_wait_a_start_delay(plan):
    m1, m2 = build_missions(plan, ORIGIN, "px4")
    assert m1.start_delay_s == pytest.approx(3.0) and m2.start_delay_s == 0.0
    holds = [it.param1 for it in m1.items if it.command == MAV_CMD_NAV_WAYPOINT]
    assert max(holds) == pytest.approx(4.2, abs=0.05)  # the 4.2 s wait at (16.67, 0, 17.5)
    assert [h for h in holds if h > 0.05] == [max(holds)]


@pytest.mark.parametrize("autopilot", PROFILES)
@pytest.mark.parametrize("resample_s", [0.0, 0.5, 1.0, 2.0])
def test_replay_stays_within_2_m_of_the_plan(plan, autopilot, resample_s):
    for mission in build_missions(plan, ORIGIN, autopilot, resample_s):
        track = replay_mission(mission)
        gap, when = max_deviation(flight_path(plan.trajectories[mission.uav - 1]), track)
        assert gap < 2.0, f"UAV {mission.uav} is {gap:.2f} m off the plan at t = {when:.2f} s"
        # And it arrives: the replay ends where the plan ends, close to when it ends.
        end = plan.trajectories[mission.uav - 1]
        assert abs(track.t[-1] - end.t[-1]) < 1.0
        np.testing.assert_allclose(track.xyz[-1], end.xyz[-1], atol=0.02)


def test_replay_detects_a_mission_that_does_not_keep_time(plan):
    """The 2 m check can fail: a mission flown 20% too fast drifts from the plan."""
    mission = build_missions(plan, ORIGIN, "px4")[1]
    fast = tuple(
        it.__class__(**{**it.__dict__, "param2": it.param2 * 1.2})
        if it.command == MAV_CMD_DO_CHANGE_SPEED
        else it
        for it in mission.items
    )
    track = replay_mission(mission.__class__(**{**mission.__dict__, "items": fast}))
    gap, _ = max_deviation(flight_path(plan.trajectories[1]), track)
    assert gap > 2.0


@st.composite
def relay_paths(draw):
    """Grid-like paths from the ground at <= 2.5 m/s with random waits."""
    n = draw(st.integers(2, 7))
    pts = [np.array([5.0, 5.0, 0.0])]
    t = [0.0]
    for _ in range(n):
        if draw(st.booleans()) and len(pts) > 1:
            pts.append(pts[-1].copy())
            t.append(t[-1] + draw(st.floats(0.3, 6.0)))
            continue
        step = np.array([draw(st.sampled_from([-8.33, 0.0, 8.33])) for _ in range(2)] + [0.0])
        step[2] = draw(st.sampled_from([0.0, 8.75])) if len(pts) > 1 else 17.5
        if not step.any():
            step[0] = 8.33
        speed = draw(st.floats(0.5, 2.5))
        pts.append(pts[-1] + step)
        t.append(t[-1] + float(np.linalg.norm(step)) / speed)
    return trajectory_from_arrays(1, t, pts)


@settings(max_examples=40, deadline=None)
@given(relay_paths(), st.sampled_from(PROFILES), st.sampled_from([0.0, 0.5, 1.0]))
def test_replay_within_2_m_on_random_paths(traj, autopilot, resample_s):
    mission = build_mission(traj, ORIGIN, autopilot, MissionOptions(resample_s=resample_s))
    gap, when = max_deviation(flight_path(traj), replay_mission(mission))
    # PX4 climbs a vertical leg at its one MPC_Z_V_AUTO_UP (the plan's fastest climb): a
    # slower vertical leg arrives early and holds at its end (seen: 2.02 m ahead).
    assert gap < (2.0 if autopilot == "ardupilot" else 2.5), f"{gap:.2f} m at t = {when:.2f} s"


def test_a_plan_too_fast_is_refused():
    traj = trajectory_from_arrays(2, [0, 1], [[0, 0, 0], [0, 0, 30]])
    with pytest.raises(PlanFileError) as err:
        build_mission(traj, ORIGIN, "px4")
    assert err.value.field == "trajectories[1]" and "30.00 m/s" in err.value.message


def test_bad_options_name_the_option():
    with pytest.raises(MissionConfigError) as err:
        MissionOptions(acceptance_radius_m=-1)
    assert err.value.field == "acceptance_radius_m"
    with pytest.raises(MissionConfigError) as err:
        build_missions(parse_plan(demo_plan()), ORIGIN, "apm")
    assert err.value.field == "autopilot"


def test_a_uav_that_never_moves_takes_off_and_loiters():
    traj = trajectory_from_arrays(1, [0.0, 10.0], [[1, 2, 0], [1, 2, 0]])
    mission = build_mission(traj, ORIGIN, "px4")
    assert [it.command for it in mission.items] == [
        MAV_CMD_NAV_TAKEOFF,
        MAV_CMD_NAV_LOITER_UNLIM,
        MAV_CMD_NAV_LOITER_UNLIM,
    ]
    assert mission.items[0].z == pytest.approx(5.0)  # the safe take-off height


def test_a_mission_beyond_the_mavlink_item_limit_is_refused_naming_the_uav():
    # 70 000 s of a slow straight line: one waypoint per resampled second.
    traj = trajectory_from_arrays(2, [0.0, 70_000.0], [[0.0, 0, 10], [700.0, 0, 10]])
    with pytest.raises(PlanFileError) as info:
        build_mission(traj, ORIGIN, "px4", MissionOptions(resample_s=1.0))
    assert info.value.field == "trajectories[1]"
    assert "65535" in info.value.message and "resample" in info.value.message
    assert build_mission(traj, ORIGIN, "px4", MissionOptions(resample_s=60.0)).count < 2000


def test_a_plan_with_a_speed_reserve_may_catch_up_at_its_v_max():
    """A plan made with speed_reserve_mps flies below its v_max_mps: its missions may
    command up to v_max_mps (the speed limit), a plan without one its fastest leg."""
    doc = demo_plan()
    plain = build_missions(parse_plan(doc), ORIGIN, "px4")
    reserved = {**doc, "v_max_mps": 3.0, "speed_reserve_mps": 0.5}
    kept = build_missions(parse_plan(reserved), ORIGIN, "px4")
    asked = build_missions(
        parse_plan(reserved),
        ORIGIN,
        "px4",
        options=MissionOptions(speed_limit_mps=2.8),
    )
    assert all(2.0 < m.speed_limit_mps < 2.7 for m in plain)  # each relay's fastest leg
    assert [m.speed_limit_mps for m in kept] == [3.0, 3.0]
    assert [m.speed_limit_mps for m in asked] == [2.8, 2.8]
