"""Channel models, link budget and relay rates: hand-checked values and properties."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from prfi_ros.planning import (
    FreeSpaceLosChannel,
    RadioProfile,
    Scene,
    TomographicChannel,
    hop_thresholds,
    load_radio_profile,
    load_scene,
    rates_from_capacities,
    relay_rates,
)


@pytest.fixture(scope="module")
def paper():
    return load_scene("paper_city"), load_radio_profile("paper")


def test_paper_profile_free_space_capacities_by_hand(paper):
    _, radio = paper
    # SNR_dB = 17 + 12 + 12 + 20 log10(λ/4π) + 67 - 20 log10(d), λ = c/6 GHz
    lam = 299_792_458.0 / 6e9
    snr_1m = 17 + 24 + 20 * math.log10(lam / (4 * math.pi)) + 67
    assert snr_1m == pytest.approx(60.0, abs=0.02)
    for d, mbps in [(10.0, 266), (50.0, 173), (100.0, 133)]:
        by_hand = 20e6 * math.log2(1 + 10 ** ((snr_1m - 20 * math.log10(d)) / 10))
        assert round(by_hand / 1e6) == mbps
        assert float(radio.capacity_bps(d)) == pytest.approx(by_hand, rel=1e-12)
    assert radio.noise_power_dbm == -67.0


def test_literal_profile_differs_by_30_db():
    a, b = load_radio_profile("paper"), load_radio_profile("paper_literal")
    assert a.snr_at_1m_db - b.snr_at_1m_db == pytest.approx(-30.0)


def test_los_channel_free_space_with_los_zero_without(paper):
    scene, radio = paper
    ch = FreeSpaceLosChannel(scene, radio)
    p = np.array([[0.0, 0.0, 50.0], [5.0, 15.0, 20.0]])
    q = np.array([[0.0, 50.0, 50.0], [25.0, 15.0, 20.0]])  # second crosses building b00
    c = ch.capacity(p, q)
    assert c[0] == pytest.approx(float(radio.capacity_bps(50.0)))
    assert c[1] == 0.0


def test_absorption_of_segment_crossing_a_building_with_known_length(paper):
    scene, radio = paper
    tomo = TomographicChannel(scene, radio)
    # along y = 15 at 20 m height from x = 5 to 25: 10 m inside b00 ([10, 20]), 1 dB/m
    p, q = np.array([5.0, 15.0, 20.0]), np.array([25.0, 15.0, 20.0])
    assert float(tomo.absorption_db(p, q)[0]) == pytest.approx(10.0)
    expect = float(radio.capacity_bps(20.0, 10.0))
    assert float(tomo.capacity(p, q)[0]) == pytest.approx(expect)
    # a diagonal through the corner region: from (5,5,20) to (25,25,20) crosses
    # [10,20]^2 over a length of 10·√2 m
    d = tomo.absorption_db([5.0, 5.0, 20.0], [25.0, 25.0, 20.0])
    assert float(d[0]) == pytest.approx(10 * math.sqrt(2))
    # over the roofs: no absorption
    assert float(tomo.absorption_db([5.0, 15.0, 45.0], [25.0, 15.0, 45.0])[0]) == 0.0


def test_ground_links_pass_through_buildings_standing_on_the_ground(paper):
    scene, radio = paper
    tomo = TomographicChannel(scene, radio)
    assert float(tomo.absorption_db([5.0, 15.0, 0.0], [25.0, 15.0, 0.0])[0]) == pytest.approx(10.0)
    assert FreeSpaceLosChannel(scene, radio).capacity([5.0, 15.0, 0.0], [25, 15, 0])[0] == 0.0


def test_tomographic_never_below_los_channel(paper):
    scene, radio = paper
    rng = np.random.default_rng(0)
    p = rng.uniform([0, 0, 0], [100, 100, 70], size=(500, 3))
    q = rng.uniform([0, 0, 0], [100, 100, 70], size=(500, 3))
    los = FreeSpaceLosChannel(scene, radio).capacity(p, q)
    tomo = TomographicChannel(scene, radio).capacity(p, q)
    assert np.all(tomo >= los)
    assert np.any(tomo > los)  # some links cross buildings


def test_overlapping_boxes_are_not_counted_twice():
    radio = RadioProfile(6e9, 20e6, 17, 12, 12, -67)
    scene = Scene.from_dict(
        {
            "region": {"min": [0, 0, 0], "max": [50, 50, 30]},
            "fly_heights": {"min": 5, "max": 30},
            "buildings": [
                {"min": [10, 10, 0], "max": [30, 20, 20], "absorption_db_per_m": 1.0},
                {"min": [20, 10, 0], "max": [40, 20, 20], "absorption_db_per_m": 2.0},
            ],
        }
    )
    # along y = 15, z = 10 from x = 0 to 50: [10,20] at 1, [20,40] at max(1,2) = 2 dB/m
    a = TomographicChannel(scene, radio).absorption_db([0.0, 15, 10], [50.0, 15, 10])
    assert float(a[0]) == pytest.approx(10 * 1 + 20 * 2)


def test_relay_rates_recursion_by_hand(paper):
    caps = np.array([[300.0, 200.0, 150.0], [300.0, 5.0, 150.0], [20.0, 200.0, 150.0]])
    r, r_ue = rates_from_capacities(caps, r_cc_bps=10.0)
    assert r.tolist() == [[300.0, 200.0], [300.0, 5.0], [20.0, 10.0]]
    assert r_ue.tolist() == [150.0, 0.0, 0.0]
    # relay_rates on real positions: K = 3, all at the BS column
    scene, radio = paper
    ch = FreeSpaceLosChannel(scene, radio)
    bs, ue = np.array([5.0, 5.0, 0.0]), np.array([5.0, 5.0, 40.0])
    cfg = np.array([[[5.0, 5.0, 10.0], [5.0, 5.0, 20.0], [5.0, 5.0, 30.0]]])
    r3, rue3 = relay_rates(ch, bs, cfg, ue, 1e3)
    c10 = float(radio.capacity_bps(10.0))
    assert r3[0].tolist() == pytest.approx([c10, c10 - 1e3, c10 - 2e3])
    assert rue3[0] == pytest.approx(c10 - 3e3)


@settings(max_examples=60, deadline=None)
@given(
    k=st.integers(1, 6),
    caps=st.lists(st.floats(0, 1e9), min_size=7, max_size=7),
    rcc=st.floats(0, 1e7),
    rate=st.floats(1, 1e8),
)
def test_hop_thresholds_are_necessary_and_sufficient(k, caps, rcc, rate):
    c = np.asarray(caps[: k + 1])[None, :]
    r, r_ue = rates_from_capacities(c, rcc)
    feasible_connected = bool(np.all(r >= rcc) and r_ue[0] >= rate)
    assert feasible_connected == bool(np.all(c >= hop_thresholds(k, rcc, rate)))
