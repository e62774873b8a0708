"""PLAN.json reader: tolerant of extra keys, strict (and precise) about the ones it uses."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from prfi_ros.mission import PlanFileError, PlanNonFiniteError, parse_plan, read_plan
from prfi_ros.mission.testing import demo_plan
from prfi_ros.planning.errors import ErrorCode


def test_reads_trajectories_and_keeps_extra_keys():
    doc = parse_plan(demo_plan())
    assert [t.uav for t in doc.trajectories] == [1, 2]
    assert doc.trajectories[0].xyz.shape == (6, 3)
    assert doc.trajectories[1].t[-1] == pytest.approx(29.6)
    assert doc.extra["frame"] == "map"
    assert doc.ue_rate_bps == pytest.approx(1.6e8)
    # Positions between waypoints are the paper's linear interpolation.
    np.testing.assert_allclose(doc.trajectories[1].position_at(5.35), [[15.0, 6.665, 8.75]])


@pytest.mark.parametrize(
    ("mutate", "field", "words"),
    [
        (lambda d: d.pop("trajectories"), "trajectories", "missing key 'trajectories'"),
        (lambda d: d.pop("error_code"), "error_code", "missing key"),
        (lambda d: d.update(error_code="0"), "error_code", "expected an integer"),
        (lambda d: d.update(trajectories=[]), "trajectories", "non-empty list"),
        (lambda d: d["trajectories"][1][2].pop("z"), "trajectories[1][2].z", "missing key 'z'"),
        (lambda d: d["trajectories"][0][1].update(x="5"), "trajectories[0][1].x", "a string"),
        (lambda d: d["trajectories"][0][1].update(x=True), "trajectories[0][1].x", "boolean"),
        (lambda d: d["trajectories"][0][3].update(t=10.7), "trajectories[0][3].t", "increase"),
        (lambda d: d["trajectories"][0][0].update(t=-1), "trajectories[0][0].t", "negative"),
        (lambda d: d["trajectories"].append({}), "trajectories[2]", "non-empty list"),
    ],
)
def test_bad_input_names_the_field(mutate, field, words):
    data = copy.deepcopy(demo_plan())
    mutate(data)
    with pytest.raises(PlanFileError) as err:
        parse_plan(data)
    assert err.value.field == field
    assert words in err.value.message
    assert err.value.code == ErrorCode.INVALID_ARGUMENT


def test_non_finite_numbers_have_their_own_code(tmp_path):
    path = tmp_path / "plan.json"
    text = json.dumps(demo_plan()).replace('"y": 8.33', '"y": NaN', 1)
    path.write_text(text)
    with pytest.raises(PlanNonFiniteError) as err:
        read_plan(path)
    assert err.value.code == ErrorCode.NON_FINITE_INPUT
    assert err.value.field.endswith(".y")


def test_a_failed_plan_is_refused_with_its_message():
    data = {
        "status": "failure",
        "error_code": 14,
        "message": "hop 2 cannot reach 3e8 bit/s",
        "trajectories": [],
    }
    with pytest.raises(PlanFileError) as err:
        parse_plan(data)
    assert err.value.field == "error_code"
    assert "hop 2 cannot reach" in err.value.message and "failure" in err.value.message


def test_unreadable_files_say_why(tmp_path):
    with pytest.raises(PlanFileError, match="cannot read"):
        read_plan(tmp_path / "absent.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(PlanFileError, match=r"is not JSON: .* line 1"):
        read_plan(bad)


def test_reads_what_prfi_plan_prints():
    """The real planner's JSON output (PlanResult.to_json_dict) is a valid PLAN.json."""
    from prfi_ros.planning import Planner, PlanRequest, load_radio_profile, load_scene

    planner = Planner(load_scene("paper_city"), load_radio_profile("paper"))
    result = planner.plan(PlanRequest(bs=(5, 5, 0), ue=(60, 95, 0), rate_bps=1.6e8, seed=1))
    doc = parse_plan(json.loads(json.dumps(result.to_json_dict())))
    assert len(doc.trajectories) == 2
    assert all(t.t[0] == 0.0 and np.all(np.diff(t.t) > 0) for t in doc.trajectories)
