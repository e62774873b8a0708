"""PlanRequest ue_stretch: a destination that serves a walking UE's predicted positions too.

The paper city with the real planner; rates checked on the planning channel (the one the
destination sets use) and on the evaluation channel at the stretch's points.
"""

import numpy as np
import pytest

from prfi_ros.planning import Planner, PlanRequest, load_radio_profile, load_scene, relay_rates
from prfi_ros.planning.errors import ErrorCode

BS = (5.0, 5.0, 0.0)
UE = (95.0, 95.0, 0.0)
RATE = 100e6
#: The east street southwards from the UE, every 5 m down to y = 65.
STRETCH = [(95.0, y, 0.0) for y in np.arange(90.0, 64.0, -5.0)]


@pytest.fixture(scope="module")
def city():
    planner = Planner(load_scene("paper_city"), load_radio_profile("paper"))
    planner.prepare()
    return planner


def _destination(result) -> np.ndarray:
    return np.stack([tr.positions[-1] for tr in result.trajectories])[None]


def _rates(channel, dest: np.ndarray, points) -> list[float]:
    return [float(relay_rates(channel, np.array(BS), dest, np.array(p), 1e3)[1][0]) for p in points]


def test_the_destination_serves_every_stretch_point(city):
    alone = city.plan(PlanRequest(bs=BS, ue=UE, rate_bps=RATE, seed=1))
    walking = city.plan(PlanRequest(bs=BS, ue=UE, rate_bps=RATE, seed=1, ue_stretch=STRETCH))
    assert alone.ok and walking.ok, (alone.message, walking.message)
    # The plan for the UE's point alone loses it somewhere down the street ...
    assert min(_rates(city.planning_channel, _destination(alone), STRETCH)) < RATE
    # ... the one for the stretch serves every point of it, and the UE itself.
    planned = _rates(city.planning_channel, _destination(walking), [UE, *STRETCH])
    assert min(planned) >= RATE, planned
    assert walking.ue == UE  # T_c is judged at ue


def test_prfi_plus_ends_where_the_stretch_is_served_too(city):
    """PRFI+ cuts its path at the earliest hover that serves the UE; with a stretch that
    hover must serve every stretch point too (on the channel its refinement judges on,
    the evaluation channel), while T_c is still judged at ue."""
    alone = city.plan(PlanRequest(bs=BS, ue=UE, rate_bps=RATE, seed=1, planner="prfi_plus"))
    walking = city.plan(
        PlanRequest(bs=BS, ue=UE, rate_bps=RATE, seed=1, planner="prfi_plus", ue_stretch=STRETCH)
    )
    assert alone.ok and walking.ok, (alone.message, walking.message)
    judge = city.evaluation_channel
    assert min(_rates(judge, _destination(alone), STRETCH)) < RATE  # loses the walk
    served = _rates(judge, _destination(walking), [UE, *STRETCH])
    assert min(served) >= RATE * (1 - 1e-9), served
    assert walking.ue == UE and walking.connection_time_s < 60.0


def test_a_stretch_from_the_air_starts_where_the_relays_are(city):
    first = city.plan(PlanRequest(bs=BS, ue=UE, rate_bps=RATE, seed=1))
    start = _destination(first)[0]
    res = city.plan(
        PlanRequest(
            bs=BS, ue=UE, rate_bps=RATE, seed=1, start_config=start.tolist(), ue_stretch=STRETCH
        )
    )
    assert res.ok, res.message
    assert np.allclose([tr.positions[0] for tr in res.trajectories], start)
    assert min(_rates(city.planning_channel, _destination(res), STRETCH)) >= RATE


@pytest.mark.parametrize(
    ("stretch", "planner", "field", "code"),
    [
        (
            [(95.0, 90.0, 0.0), (15.0, 15.0, 0.0)],
            "prfi",
            "ue_stretch[1]",
            ErrorCode.INSIDE_OBSTACLE,
        ),
        ([(95.0, 90.0, -3.0)], "prfi", "ue_stretch[0]", ErrorCode.OUTSIDE_REGION),
        ([(95.0, float("nan"), 0.0)], "prfi", "ue_stretch[0][1]", ErrorCode.NON_FINITE_INPUT),
        ([(95.0, 90.0, 0.0)], "benchmark2", "ue_stretch", ErrorCode.INVALID_ARGUMENT),
        ("95,90,0", "prfi", "ue_stretch", ErrorCode.INVALID_ARGUMENT),
    ],
)
def test_bad_stretches_are_refused_naming_the_point(city, stretch, planner, field, code):
    res = city.plan(
        PlanRequest(bs=BS, ue=UE, rate_bps=RATE, seed=1, planner=planner, ue_stretch=stretch)
    )
    assert not res.ok
    assert res.error_code == code and res.field == field, (res.field, res.message)


def test_an_empty_stretch_is_the_plan_of_the_ue_alone(city):
    alone = city.plan(PlanRequest(bs=BS, ue=UE, rate_bps=RATE, seed=3))
    empty = city.plan(PlanRequest(bs=BS, ue=UE, rate_bps=RATE, seed=3, ue_stretch=[]))
    assert alone.ok and empty.ok
    for a, b in zip(alone.trajectories, empty.trajectories, strict=True):
        assert np.array_equal(a.times, b.times) and np.array_equal(a.positions, b.positions)


#: The two other corners of the city: no destination serves them and the UE at (95, 95)
#: at 160 Mbit/s (UNREACHABLE_RATE), while the street stretch and the UE alone plan.
FAR = [(5.0, 95.0, 0.0), (95.0, 5.0, 0.0)]
FAST = 160e6


def test_stretches_in_one_call_plan_the_first_that_plans(city):
    """ue_stretch_sizes: the far stretch fails, the UE alone plans, in one call; the
    result is the plan of the UE alone (same seed, bit for bit)."""
    far = city.plan(PlanRequest(bs=BS, ue=UE, rate_bps=FAST, seed=1, ue_stretch=FAR))
    assert not far.ok and far.error_code in (
        ErrorCode.UNREACHABLE_RATE,
        ErrorCode.NO_VALID_TRAJECTORY,
    ), far.message
    both = city.plan(
        PlanRequest(
            bs=BS,
            ue=UE,
            rate_bps=FAST,
            seed=1,
            ue_stretch=FAR + STRETCH,
            ue_stretch_sizes=[2, 6, 0],
        )
    )
    assert both.ok, both.message
    assert both.diagnostics["ue_stretch_part"] == 1  # the street stretch, after the far one
    tries = both.diagnostics["ue_stretch_tries"]
    assert [t["points"] for t in tries] == [2, 6]
    assert tries[0]["error"] == far.error_code.name and tries[1]["error"] == "SUCCESS"
    alone_ladder = city.plan(
        PlanRequest(bs=BS, ue=UE, rate_bps=FAST, seed=1, ue_stretch=FAR, ue_stretch_sizes=[2, 0])
    )
    alone = city.plan(PlanRequest(bs=BS, ue=UE, rate_bps=FAST, seed=1))
    assert alone_ladder.ok and alone_ladder.diagnostics["ue_stretch_part"] == 1
    for a, b in zip(alone.trajectories, alone_ladder.trajectories, strict=True):
        assert np.array_equal(a.times, b.times) and np.array_equal(a.positions, b.positions)


def test_a_planner_judging_ue_alone_passes_over_the_stretches(city):
    """benchmark2 refuses a stretch: the ladder goes on to the UE alone (as the runner's
    one call per replan must), the same plan as asked for the UE alone."""
    req = dict(bs=BS, ue=UE, rate_bps=10e6, seed=1, planner="benchmark2")
    res = city.plan(
        PlanRequest(**req, ue_stretch=STRETCH + STRETCH[:3], ue_stretch_sizes=[6, 3, 0])
    )
    assert res.ok, res.message
    assert res.diagnostics["ue_stretch_part"] == 2
    assert [t["error"] for t in res.diagnostics["ue_stretch_tries"][:2]] == ["INVALID_ARGUMENT"] * 2
    alone = city.plan(PlanRequest(**req))
    for a, b in zip(alone.trajectories, res.trajectories, strict=True):
        assert np.array_equal(a.positions, b.positions)


def test_a_start_that_fails_ends_the_tries(city):
    """Relays in the air without r_CC fail every stretch alike: one try, its error."""
    res = city.plan(
        PlanRequest(
            bs=(0.0, 0.0, 0.0),
            ue=UE,
            rate_bps=RATE,
            seed=1,
            start_config=[[60, 60, 20], [65, 65, 20]],
            ue_stretch=STRETCH,
            ue_stretch_sizes=[6, 0],
        )
    )
    assert res.error_code == ErrorCode.NO_VALID_TRAJECTORY and res.field == "start_config"
    assert len(res.diagnostics["ue_stretch_tries"]) == 1


@pytest.mark.parametrize(
    ("sizes", "stretch", "field"),
    [
        ([2, 0], STRETCH, "ue_stretch_sizes"),  # 2 points, 6 given
        ([], STRETCH, "ue_stretch_sizes"),
        ([6, -1], STRETCH, "ue_stretch_sizes"),
        ([1, 1], [(95.0, 90.0, 0.0), (15.0, 15.0, 0.0)], "ue_stretch[1]"),  # in a building
    ],
)
def test_bad_stretch_sizes_are_refused_naming_the_field(city, sizes, stretch, field):
    res = city.plan(
        PlanRequest(bs=BS, ue=UE, rate_bps=RATE, seed=1, ue_stretch=stretch, ue_stretch_sizes=sizes)
    )
    assert not res.ok and res.field == field, (res.field, res.message)
