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
        ([(95.0, 90.0, 0.0)], "prfi_plus", "ue_stretch", ErrorCode.INVALID_ARGUMENT),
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
