"""Worlds to and from GeoJSON: exact round trips and clear errors."""

import json

import numpy as np
import pytest

from navbench import World, WorldError, random_world
from navbench.world.scenarios import SCENARIOS, scenario


def assert_same_world(a, b):
    np.testing.assert_array_equal(a.segments, b.segments)
    np.testing.assert_array_equal(a.circles, b.circles)
    np.testing.assert_array_equal(a.line_segments, b.line_segments)
    assert a.start == b.start and a.goal == b.goal
    assert a.hash == b.hash
    assert a.solid.equals(b.solid)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_scenarios_round_trip(name):
    world = scenario(name)
    back = World.from_geojson(world.to_geojson())
    assert_same_world(world, back)
    assert back.name == name


def test_random_world_round_trips_through_a_file(tmp_path):
    world = random_world(3, size=(3.0, 4.0), clutter=0.25)
    path = tmp_path / "room.geojson"
    world.to_geojson(path)
    assert_same_world(world, World.from_geojson(path))


def _doc(*features):
    return {"type": "FeatureCollection", "features": list(features)}


def _feature(kind, geometry, **props):
    return {"type": "Feature", "properties": {"kind": kind, **props}, "geometry": geometry}


def square(x0, y0, x1, y1):
    return {"type": "Polygon", "coordinates": [[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]]}


def test_user_world_with_every_kind():
    doc = _doc(
        _feature("wall", square(-0.05, -0.05, 0.0, 1.0)),
        _feature("wall", {"type": "LineString", "coordinates": [[0, 1], [1, 1]]}, width=0.02),
        _feature("obstacle", {"type": "Point", "coordinates": [0.5, 0.5]}, radius=0.1),
        _feature("obstacle", square(0.7, 0.7, 0.8, 0.8)),
        _feature("line", {"type": "LineString", "coordinates": [[0.1, 0.1], [0.9, 0.1]]},
                 width=0.01, reflectance=0.2),
        _feature("start", {"type": "Point", "coordinates": [0.2, 0.3]}, theta=1.0),
        _feature("goal", {"type": "Point", "coordinates": [0.9, 0.5]}),
    )
    world = World.from_geojson(doc)
    np.testing.assert_array_equal(world.circles, [[0.5, 0.5, 0.1]])
    assert world.walls[1].area == pytest.approx(0.02 * 1.0)
    assert world.start == (0.2, 0.3, 1.0) and world.goal == (0.9, 0.5)
    assert world.lines[0].width == 0.01 and world.lines[0].reflectance == 0.2
    assert_same_world(world, World.from_geojson(world.to_geojson()))


START = _feature("start", {"type": "Point", "coordinates": [0.5, 0.5]})
WALL = _feature("wall", square(0, 0, 0.1, 0.1))


@pytest.mark.parametrize(
    "doc,fragment",
    [
        ({"type": "Feature"}, "FeatureCollection"),
        (_doc(WALL), "no feature of kind 'start'"),
        (_doc(WALL, START, {"type": "Feature", "properties": {}, "geometry": None}), "feature 2: needs a 'kind'"),
        (_doc(WALL, START, _feature("lamp", square(0, 0, 1, 1))), "unknown kind 'lamp'"),
        (_doc(START, _feature("obstacle", {"type": "Point", "coordinates": [0, 0]})), "radius"),
        (_doc(START, _feature("obstacle", {"type": "Point", "coordinates": [0, 0]}, radius=-1)), "positive"),
        (_doc(START, _feature("obstacle", {"type": "Polygon", "coordinates": "x"})), "malformed geometry"),
        (_doc(_feature("wall", square(0, 0, 1, 1)), START), "start lies inside"),
        (_doc(WALL, START, _feature("line", square(0, 0, 1, 1))), "a line must be a LineString"),
    ],
)
def test_malformed_worlds_name_the_problem(doc, fragment):
    with pytest.raises(WorldError, match=fragment):
        World.from_geojson(doc)


def test_errors_name_the_file(tmp_path):
    path = tmp_path / "broken.geojson"
    path.write_text("{not json")
    with pytest.raises(WorldError, match="broken.geojson: not valid JSON"):
        World.from_geojson(path)
    path.write_text(json.dumps(_doc(WALL)))
    with pytest.raises(WorldError, match="broken.geojson"):
        World.from_geojson(path)
    with pytest.raises(WorldError, match="missing.geojson: cannot read"):
        World.from_geojson(tmp_path / "missing.geojson")
