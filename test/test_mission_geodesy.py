"""ENU <-> WGS-84 through pymap3d, and origin parsing."""

from __future__ import annotations

import numpy as np
import pymap3d
import pytest

from prfi_ros.mission import MissionConfigError, Origin, enu_to_global, global_to_enu
from prfi_ros.mission.geodesy import parse_origin

ORIGIN = Origin(47.397742, 8.545594, 488.0)


def test_round_trip_within_quantization():
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-2000, 2000, (2, 500))
    z = rng.uniform(0, 120, 500)
    lat, lon, rel = enu_to_global(x, y, z, ORIGIN)
    assert lat.dtype.kind == "i" and np.all(np.abs(lat) < 2**31)
    bx, by, bz = global_to_enu(lat, lon, rel, ORIGIN)
    # 1e-7 degree is about 1.1 cm of latitude.
    assert np.max(np.hypot(bx - x, by - y)) < 0.02
    np.testing.assert_allclose(bz, z)


def test_agrees_with_pymap3d_directly():
    lat, lon, rel = enu_to_global([100.0], [-250.0], [40.0], ORIGIN)
    ref_lat, ref_lon, _ = pymap3d.enu2geodetic(100.0, -250.0, 40.0, *vars(ORIGIN).values())
    assert lat[0] == round(ref_lat * 1e7) and lon[0] == round(ref_lon * 1e7)
    assert rel[0] == 40.0
    # North is +y: the latitude grows with y, the longitude with x.
    north, east = enu_to_global([0.0, 10.0], [10.0, 0.0], [0.0, 0.0], ORIGIN)[:2]
    assert north[0] > round(ORIGIN.lat_deg * 1e7) and east[1] > round(ORIGIN.lon_deg * 1e7)


def test_altitudes_are_relative_to_the_takeoff_ground():
    _, _, rel = enu_to_global([0.0], [0.0], [30.0], ORIGIN, ground_z_m=2.0)
    assert rel[0] == 28.0


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("47.3,8.5", "origin"),
        ("a,b,c", "origin"),
        ("95,8.5,10", "origin.lat"),
        ("47,190,10", "origin.lon"),
        ("47,8,nan", "origin.alt"),
    ],
)
def test_bad_origins_name_the_part(text, field):
    with pytest.raises(MissionConfigError) as err:
        parse_origin(text)
    assert err.value.field == field


def test_parse_origin():
    assert parse_origin(" 47.397742, 8.545594 ,488") == ORIGIN
