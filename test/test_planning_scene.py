"""Scenes: YAML loading and validation, the flight grid, voxel fields and their round trip."""

import numpy as np
import pytest
import yaml

from prfi_ros.planning import (
    ConfigError,
    FlightGrid,
    InvalidMapError,
    Planner,
    PlanRequest,
    Scene,
    TomographicChannel,
    VoxelField,
    load_radio_profile,
    load_scene,
)

BUNDLED = ["paper_city", "downtown", "open_field"]


@pytest.fixture(scope="module")
def paper_city():
    return load_scene("paper_city")


def test_paper_city_matches_the_field_notes(paper_city):
    s = paper_city
    assert len(s.obstacles) == 9
    assert {b.hi[2] for b in s.obstacles} == {40.0}
    assert {b.absorption_db_per_m for b in s.obstacles} == {1.0}
    xs = sorted({(b.lo[0], b.hi[0]) for b in s.obstacles})
    assert xs == [(10, 20), (40, 50), (70, 85)]
    assert (s.min_fly_height, s.max_fly_height) == (10.0, 70.0)
    grid = FlightGrid(s)
    assert grid.counts == (12, 12, 8) and grid.n_points == 789
    assert grid.spacing == pytest.approx((100 / 12, 100 / 12, 70 / 8))
    assert grid.points[:, 2].min() == pytest.approx(17.5)
    assert grid.points[:, 2].max() == pytest.approx(61.25)
    assert grid.h_max == pytest.approx(43.75)


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scenes_load_and_have_a_grid(name):
    scene = load_scene(name)
    grid = FlightGrid(scene)
    assert grid.n_points > 100
    assert len(grid.adj_src) > 0


def test_other_scenes_differ_in_kind():
    downtown, open_field = load_scene("downtown"), load_scene("open_field")
    extent = np.subtract(downtown.region_hi, downtown.region_lo)
    assert extent[0] >= 300 and extent[1] >= 300
    assert len(downtown.obstacles) > 9 and downtown.tallest_obstacle_m > 40
    assert len(open_field.no_fly_zones) >= 1


def _write(tmp_path, data):
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


BASE = {
    "region": {"min": [0, 0, 0], "max": [50, 50, 30]},
    "fly_heights": {"min": 5, "max": 30},
    "buildings": [{"name": "a", "min": [10, 10, 0], "max": [20, 20, 20]}],
}


@pytest.mark.parametrize(
    ("change", "key"),
    [
        (lambda d: d["buildings"][0].update(max=[5, 20, 20]), "buildings[0].max"),
        (lambda d: d["buildings"][0].update(min=[10, 10]), "buildings[0].min"),
        (lambda d: d["buildings"][0].update(min=[10, "x", 0]), "buildings[0].min[1]"),
        (lambda d: d["buildings"][0].update(height=3), "buildings[0].height"),
        (lambda d: d["fly_heights"].update(min=40), "fly_heights"),
        (lambda d: d["region"].pop("max"), "region.max"),
        (lambda d: d.update(colour="red"), "colour"),
        (lambda d: d.update(flight_grid={"counts": [1, 2, 3]}), "flight_grid.counts"),
        (
            lambda d: d["buildings"][0].update(absorption_db_per_m=-1),
            "buildings[0].absorption_db_per_m",
        ),
        (lambda d: d["buildings"][0].update(max=[80, 20, 20]), "buildings[0]"),
    ],
)
def test_bad_scene_yaml_names_the_dotted_key(tmp_path, change, key):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    change(data)
    with pytest.raises(ConfigError) as info:
        load_scene(_write(tmp_path, data))
    assert info.value.field == key
    assert info.value.code.name == "INVALID_CONFIG"


@pytest.mark.parametrize(
    ("content", "reason"),
    [(b"\x89PNG\r\n\x1a\n\xff\xfe", "not a text"), (b"region: [unclosed", "not valid YAML")],
)
def test_unreadable_scene_and_radio_files_are_config_errors(tmp_path, content, reason):
    """A binary or broken file is a ConfigError naming it, never a UnicodeDecodeError."""
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(content)
    for load in (load_scene, load_radio_profile):
        with pytest.raises(ConfigError) as info:
            load(bad)
        assert info.value.field == str(bad) and reason in info.value.message


def test_missing_scene_file_is_a_config_error():
    with pytest.raises(ConfigError):
        load_scene("no_such_scene")


def test_voxel_round_trip_is_exact_for_the_paper_city(paper_city):
    vox = paper_city.to_voxels(5.0)
    assert vox.dims == (20, 20, 14)
    # obstacle volume: 9 buildings, 40 m tall; footprints 10x10 (4), 10x15 (4), 15x15 (1)
    assert vox.obstacle.sum() * 125 == pytest.approx(40 * (4 * 100 + 4 * 150 + 225))
    back = Scene.from_voxels(vox, 10, 70, grid=paper_city.grid, name="vox")

    def key(boxes):
        lo, hi, alpha, obst = boxes
        return sorted(map(tuple, np.c_[lo, hi, alpha, obst].round(9)))

    assert key(paper_city.solid_boxes) == key(back.solid_boxes)
    rng = np.random.default_rng(1)
    p = rng.uniform(0, [100, 100, 70], size=(2000, 3))
    q = rng.uniform(0, [100, 100, 70], size=(2000, 3))
    radio = load_radio_profile("paper")
    a = TomographicChannel(paper_city, radio).absorption_db(p, q)
    b = TomographicChannel(back, radio).absorption_db(p, q)
    assert np.allclose(a, b, atol=1e-9)
    assert np.any(a > 0)


def test_voxel_merging_of_a_fine_field_gives_few_boxes(paper_city):
    vox = paper_city.to_voxels(1.0)
    back = Scene.from_voxels(vox, 10, 70, grid=paper_city.grid)
    assert len(back.obstacles) == 9  # each building merges back into one box


def test_general_voxel_field_with_absorbers_and_no_fly():
    absorption = np.zeros((10, 10, 5))
    obstacle = np.zeros((10, 10, 5), dtype=bool)
    no_fly = np.zeros((10, 10, 5), dtype=bool)
    absorption[2:4, 2:4, :3] = 2.0
    obstacle[2:4, 2:4, :3] = True
    absorption[6:8, :, :2] = 0.5  # a hedge: absorbs but is not an obstacle
    no_fly[:, 8:, :] = True
    vox = VoxelField((0, 0, 0), (10.0, 10.0, 10.0), absorption, obstacle, no_fly)
    scene = Scene.from_voxels(vox, 10, 50)
    assert len(scene.obstacles) == 1 and scene.obstacles[0].absorption_db_per_m == 2.0
    assert len(scene.absorbers) == 1 and len(scene.no_fly_zones) == 1
    radio = load_radio_profile("paper")
    a = TomographicChannel(scene, radio).absorption_db([0, 50, 5], [100, 50, 5])
    assert float(a[0]) == pytest.approx(20 * 0.5)
    assert not scene.in_flight_region([[50, 90, 30]])[0]


def test_malformed_voxel_fields_raise_invalid_map():
    good = np.zeros((2, 2, 2))
    with pytest.raises(InvalidMapError) as info:
        VoxelField((0, 0, 0), (1, 1, 1), good, np.zeros((2, 2, 3), bool), np.zeros_like(good))
    assert info.value.field == "obstacle"
    with pytest.raises(InvalidMapError):
        VoxelField((0, 0, 0), (0, 1, 1), good, good > 0, good > 0)
    with pytest.raises(InvalidMapError):
        VoxelField((0, 0, 0), (1, 1, 1), good - 1, good > 0, good > 0)


def test_plans_on_the_voxelised_city_equal_plans_on_the_box_city(paper_city):
    radio = load_radio_profile("paper")
    back = Scene.from_voxels(paper_city.to_voxels(5.0), 10, 70, grid=paper_city.grid)
    a, b = Planner(paper_city, radio), Planner(back, radio)
    assert a.grid.n_points == b.grid.n_points
    assert np.array_equal(a.prepared.capacities.dense, b.prepared.capacities.dense)
    for bs, ue in [((5, 5, 0), (95, 95, 0)), ((30, 95, 0), (60, 5, 0))]:
        req = PlanRequest(bs=bs, ue=ue, rate_bps=100e6, seed=7)
        ra, rb = a.plan(req), b.plan(req)
        assert ra.status == rb.status == "success"
        assert ra.connection_time_s == pytest.approx(rb.connection_time_s)
        for ta, tb in zip(ra.trajectories, rb.trajectories, strict=True):
            assert np.allclose(ta.positions, tb.positions)
            assert np.allclose(ta.times, tb.times)


def test_voxel_field_overhanging_the_region_is_clipped(paper_city):
    vox = paper_city.to_voxels(3.0)  # 34 × 34 × 24 voxels: 102 × 102 × 72 m
    assert vox.upper[0] > paper_city.region_hi[0]
    back = Scene.from_voxels(
        vox, 10, 70, region_lo=paper_city.region_lo, region_hi=paper_city.region_hi
    )
    assert back.region_hi == paper_city.region_hi
    assert all(b.hi[0] <= 100 and b.hi[2] <= 70 for b in back.obstacles)
    assert len(back.obstacles) >= 9
