"""Property tests over random scenes and BS/UE positions (hypothesis, bounded examples).

Every returned trajectory keeps r_k >= r_CC at every sampled time, never exceeds v_max and
never enters an obstacle or no-fly zone, on the model it was planned on; T_c is finite
exactly when the status is success.

The required rate is raised above the direct BS–UE capacity of the planning model, so every
example makes the relays fly: on these small open scenes most random pairs are in line of
sight, and with the drawn rate alone nearly nine examples in ten were served directly by the
BS (relays parked at the BS, nothing to check).
"""

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from prfi_ros.experiments.draws import draw_ground_points
from prfi_ros.planning import (
    Box,
    ErrorCode,
    FreeSpaceLosChannel,
    GridSpec,
    InvalidArgumentError,
    Planner,
    PlanRequest,
    RadioProfile,
    Scene,
    evaluate,
)
from prfi_ros.planning.geometry import segments_blocked

RADIO = RadioProfile(6e9, 20e6, 17.0, 12.0, 12.0, -67.0, name="paper")

box = st.tuples(
    st.floats(2, 45), st.floats(2, 45), st.floats(4, 15), st.floats(4, 15), st.floats(4, 30)
)


@st.composite
def scenes(draw):
    buildings = [
        Box((x, y, 0.0), (x + w, y + d, h), f"b{i}", draw(st.sampled_from([0.5, 1.0, 2.0])))
        for i, (x, y, w, d, h) in enumerate(draw(st.lists(box, max_size=4)))
    ]
    no_fly = []
    if draw(st.booleans()):
        x, y = draw(st.floats(5, 40)), draw(st.floats(5, 40))
        no_fly.append(Box((x, y, 0.0), (x + 8.0, y + 8.0, 40.0), "nfz"))
    return Scene(
        region_lo=(0.0, 0.0, 0.0),
        region_hi=(60.0, 60.0, 40.0),
        min_fly_height=draw(st.floats(3, 10)),
        max_fly_height=40.0,
        obstacles=tuple(buildings),
        no_fly_zones=tuple(no_fly),
        grid=GridSpec(counts=(8, 8, 6)),
        name="random",
    )


@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(
    scene=scenes(),
    seed=st.integers(0, 10_000),
    rate=st.floats(5e6, 220e6),
    above_direct=st.floats(1.01, 1.4),
    planner=st.sampled_from([("prfi", 2), ("prfi", 1), ("prm", 2), ("prm", 3)]),
    r_cc=st.sampled_from([1e3, 1e6, 20e6]),
)
def test_returned_trajectories_are_valid_on_the_planning_model(
    scene, seed, rate, above_direct, planner, r_cc
):
    name, relays = planner
    rng = np.random.default_rng(seed)
    try:
        bs, ue = draw_ground_points(rng, scene, 2, padding_m=1.0)
    except InvalidArgumentError:  # buildings cover the ground: nothing to plan
        return
    los = FreeSpaceLosChannel(scene, RADIO)
    rate = max(rate, above_direct * float(los.capacity(bs, ue)[0]))
    p = Planner(scene, RADIO)
    req = PlanRequest(
        bs=bs.tolist(),
        ue=ue.tolist(),
        rate_bps=rate,
        relays=relays,
        planner=name,
        seed=seed,
        r_cc_bps=r_cc,
    )
    res = p.plan(req)
    assert not res.diagnostics.get("direct_link")
    assert res.ok == math.isfinite(res.connection_time_s)
    if not res.ok:
        assert res.error_code in {
            ErrorCode.UNREACHABLE_RATE,
            ErrorCode.NO_VALID_TRAJECTORY,
            ErrorCode.INSIDE_OBSTACLE,  # the BS was drawn under the no-fly zone
        }
        if res.error_code == ErrorCode.INSIDE_OBSTACLE:
            assert res.field == "bs" and "no-fly zone" in res.message
        assert res.trajectories == []
        return
    if name == "prfi":
        assert res.planned_cost_s <= res.initial_cost_s + 1e-9  # never worse than T_W^V
    ev = evaluate(res.trajectories, los, bs, ue, rate, r_cc, 2.5, dt_s=0.1)
    assert ev.feasible_rates, ev.problems
    assert ev.speed_ok and ev.max_speed_mps <= 2.5 + 1e-9
    assert ev.positions_ok, ev.problems
    assert math.isfinite(ev.connection_time_s)
    lo, hi = scene.flight_block_arrays
    for tr in res.trajectories:
        if tr.positions.shape[0] > 1:
            assert not segments_blocked(tr.positions[:-1], tr.positions[1:], lo, hi).any()
