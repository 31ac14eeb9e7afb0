"""Property tests for the ray-casting kernels (navbench.world.raycast and World.cast_rays).

References: pymunk's segment queries, shapely overlays, geometric invariances,
and the dense kernel as the reference of the batched ones.

Origins "in free space" are outside every solid with a clearance of at least
MIN_CLEARANCE: an origin within ~1e-13 m of a boundary is on it within
rounding, where hit-or-miss is decided by the last bit and no two correct
kernels need agree. Comparisons against independently computed references
drop ill-conditioned rays (see :func:`well_conditioned`): rays that graze a
vertex or a tangent, whose distance jumps under a 1e-9 perturbation.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pymunk
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from shapely import affinity
from shapely.geometry import Point

from navbench.world import epuck, raycast, sensors
from navbench.world.generate import random_world
from navbench.world.geometry import CIRCLE_QUAD_SEGS, World
from navbench.world.physics import convex_pieces
from navbench.world.scenarios import scenario

SCENARIOS = ("dense", "circle_room", "u_trap", "enclosed_goal", "wall_room")
RANDOM = ((0, (2.0, 2.0), 0.1), (1, (2.0, 2.0), 0.25), (2, (2.0, 2.0), 0.35), (3, (3.0, 2.0), 0.2))
WORLDS = [scenario(n) for n in SCENARIOS] + [random_world(s, size=z, clutter=c) for s, z, c in RANDOM]
NAMES = list(SCENARIOS) + [f"random{s}-{c}" for s, _, c in RANDOM]
INDICES = range(len(WORLDS))
by_world = pytest.mark.parametrize("i", INDICES, ids=NAMES)

MIN_CLEARANCE = 1e-9  #: m, origins closer to a solid count as on its boundary
TOL = 1e-9  #: m, agreement with independent float64 references
KERNEL_TOL = 1e-12  #: m, batched kernels against the dense one (same arithmetic)

unit = st.floats(0.0, 1.0)
angle = st.floats(-math.pi, math.pi)
ray_lists = st.lists(st.tuples(unit, unit, angle), min_size=1, max_size=30)
ranges = st.floats(0.05, 6.0)


# -- helpers ---------------------------------------------------------------------
def directions(angles):
    return np.c_[np.cos(angles), np.sin(angles)]


def free(world, points, min_clearance=MIN_CLEARANCE):
    """(N,) bool: points outside every solid by at least ``min_clearance``."""
    return ~world.inside_solid(points) & (world.clearance(points) >= min_clearance)


def free_rays(world, rays):
    """Rays (u, v, angle) with (u, v) fractions of the world's bounds, kept if the origin is free."""
    xmin, ymin, xmax, ymax = world.bounds
    r = np.array(rays, dtype=float).reshape(-1, 3)
    origins = np.c_[xmin + r[:, 0] * (xmax - xmin), ymin + r[:, 1] * (ymax - ymin)]
    keep = free(world, origins)
    assume(keep.any())
    return origins[keep], r[keep, 2]


def well_conditioned(world, origins, angles, max_range, eps=1e-9, slack=1e-6):
    """(N,) bool: rays whose distance moves by <= ``slack`` when the origin is shifted
    sideways or the angle turned by ``eps`` (no vertex or tangent graze nearby)."""
    d = world.cast_rays(origins, angles, max_range)
    normal = np.c_[-np.sin(angles), np.cos(angles)]
    ok = np.ones(len(d), dtype=bool)
    for shift, turn in ((eps, 0.0), (-eps, 0.0), (0.0, eps), (0.0, -eps)):
        ok &= np.abs(world.cast_rays(origins + shift * normal, angles + turn, max_range) - d) <= slack
    return ok


def conditioned_rays(world, rays, max_range):
    origins, angles = free_rays(world, rays)
    ok = well_conditioned(world, origins, angles, max_range)
    assume(ok.any())
    return origins[ok], angles[ok]


@st.composite
def free_point(draw, world, min_clearance=MIN_CLEARANCE):
    """A free point: uniform over the bounds, or 1e-9..0.1 m off a segment or a circle."""
    mode = draw(st.sampled_from(["uniform", "segment", "circle"] if len(world.circles) else ["uniform", "segment"]))
    candidates = []
    for _ in range(4):
        if mode == "uniform":
            xmin, ymin, xmax, ymax = world.bounds
            p = (xmin + draw(unit) * (xmax - xmin), ymin + draw(unit) * (ymax - ymin))
        elif mode == "segment":
            a, b = np.split(world.segments[draw(st.integers(0, len(world.segments) - 1))], 2)
            e = b - a
            n = np.array([-e[1], e[0]]) / np.hypot(*e)
            offset = draw(st.sampled_from([-1.0, 1.0])) * 10.0 ** draw(st.floats(-9.0, -1.0))
            p = a + draw(unit) * e + offset * n
        else:
            x, y, r = world.circles[draw(st.integers(0, len(world.circles) - 1))]
            rho = r + 10.0 ** draw(st.floats(-9.0, -1.0))
            phi = draw(angle)
            p = (x + rho * math.cos(phi), y + rho * math.sin(phi))
        candidates.append(p)
    candidates = np.array(candidates, dtype=float)
    ok = np.flatnonzero(free(world, candidates, min_clearance))
    assume(len(ok))
    return candidates[ok[0]]


def all_world_origins():
    return st.tuples(*(free_point(w) for w in WORLDS)).map(np.array)


@functools.cache
def pymunk_space(i):
    world = WORLDS[i]
    space = pymunk.Space()
    static = space.static_body
    shapes = [pymunk.Poly(static, v) for p in list(world.walls) + list(world.obstacles) for v in convex_pieces(p)]
    shapes += [pymunk.Circle(static, r, (x, y)) for x, y, r in world.circles]
    space.add(*shapes)
    return space


def pymunk_distances(space, origins, angles, max_range):
    ends = origins + max_range * directions(angles)
    out = []
    for (x0, y0), (x1, y1) in zip(origins, ends):
        hit = space.segment_query_first((x0, y0), (x1, y1), 0.0, pymunk.ShapeFilter())
        out.append(max_range if hit is None else hit.alpha * max_range)
    return np.array(out)


def shapely_distances(solid, origins, angles, max_range):
    """Distance to the nearest point of ``solid`` on each ray segment, ``max_range`` if none."""
    ends = origins + max_range * directions(angles)
    inter = shapely.intersection(shapely.linestrings(np.stack([origins, ends], axis=1)), solid)
    d = shapely.distance(shapely.points(origins), inter)
    return np.where(shapely.is_empty(inter), max_range, d)


@functools.cache
def circumscribed_solid(i):
    """``WORLDS[i].solid`` with each disc polygon grown to contain its true circle."""
    world = WORLDS[i]
    grow = 1.0 / math.cos(math.pi / (4 * CIRCLE_QUAD_SEGS))
    discs = [Point(x, y).buffer(r * grow + 1e-12, quad_segs=CIRCLE_QUAD_SEGS) for x, y, r in world.circles]
    return shapely.union_all([world.polygons, *discs])


def moved_world(world, theta, tx, ty):
    """The world rotated by ``theta`` about the origin, then translated by (tx, ty)."""
    c, s = math.cos(theta), math.sin(theta)
    move = functools.partial(affinity.affine_transform, matrix=[c, -s, s, c, tx, ty])
    centres = world.circles[:, :2] @ np.array([[c, s], [-s, c]]) + (tx, ty)
    x, y, heading = world.start
    return World(
        walls=[move(p) for p in world.walls],
        obstacles=[move(p) for p in world.obstacles],
        circles=np.c_[centres, world.circles[:, 2]],
        start=(c * x - s * y + tx, s * x + c * y + ty, heading + theta),
        name=world.name,
    )


def dense_fan(world, origin, heading, n_beams, fov, max_range):
    angles = heading + raycast.fan_angles(n_beams, fov)
    return raycast.cast_dense(np.repeat(origin[None], n_beams, axis=0), angles,
                              world.segments, world.circles, max_range)


GEOMETRY = raycast.BatchGeometry.from_arrays([(w.segments, w.circles) for w in WORLDS])
fan_params = dict(
    n_beams=st.integers(1, 400),
    fov=st.one_of(st.just(2 * math.pi), st.floats(0.1, 2 * math.pi)),
    max_range=ranges,
)
headings_st = st.lists(st.floats(-1e3, 1e3), min_size=len(WORLDS), max_size=len(WORLDS)).map(np.array)


# -- 1. pymunk ---------------------------------------------------------------
@by_world
@settings(max_examples=40, deadline=None)
@given(rays=ray_lists, max_range=ranges)
def test_cast_rays_matches_pymunk_segment_query(i, rays, max_range):
    world = WORLDS[i]
    origins, angles = conditioned_rays(world, rays, max_range)
    ours = world.cast_rays(origins, angles, max_range)
    ref = pymunk_distances(pymunk_space(i), origins, angles, max_range)
    np.testing.assert_allclose(ours, ref, rtol=0, atol=TOL)


# -- 2. shapely --------------------------------------------------------------
@by_world
@settings(max_examples=25, deadline=None)
@given(rays=ray_lists, max_range=ranges)
def test_cast_rays_between_inscribed_and_circumscribed_shapely_solids(i, rays, max_range):
    """Exact against ``world.solid`` without circles; with circles, the true distance lies
    between the distances to the circumscribed and to the inscribed (``solid``) polygons."""
    world = WORLDS[i]
    origins, angles = conditioned_rays(world, rays, max_range)
    ours = world.cast_rays(origins, angles, max_range)
    far = shapely_distances(world.solid, origins, angles, max_range)
    near = shapely_distances(circumscribed_solid(i), origins, angles, max_range)
    if not len(world.circles):
        np.testing.assert_allclose(ours, far, rtol=0, atol=TOL)
    assert np.all(near - TOL <= ours), (origins, angles, near, ours)
    assert np.all(ours <= far + TOL), (origins, angles, ours, far)


# -- 3. rigid motions --------------------------------------------------------
@by_world
@settings(max_examples=25, deadline=None)
@given(rays=ray_lists, max_range=ranges, theta=st.floats(-math.pi, math.pi, allow_subnormal=False),
       shift=st.tuples(*[st.floats(-50.0, 50.0, allow_subnormal=False)] * 2))
def test_cast_rays_invariant_under_rigid_motion(i, rays, max_range, theta, shift):
    """(Subnormal angles are excluded: GEOS 3.14's ``union_all`` then fills wall_room's room.)"""
    world = WORLDS[i]
    origins, angles = conditioned_rays(world, rays, max_range)
    moved = moved_world(world, theta, *shift)
    start = np.array(world.start[:2])
    if free(world, start[None])[0]:
        origins, angles = np.vstack([origins, start]), np.r_[angles, world.start[2]]
    c, s = math.cos(theta), math.sin(theta)
    moved_origins = origins @ np.array([[c, s], [-s, c]]) + shift
    np.testing.assert_allclose(
        moved.cast_rays(moved_origins, angles + theta, max_range),
        world.cast_rays(origins, angles, max_range),
        rtol=0, atol=TOL,
    )


# -- 4. sliding along a ray --------------------------------------------------
@by_world
@settings(max_examples=30, deadline=None)
@given(rays=ray_lists, max_range=ranges, fraction=st.floats(0.0, 0.999))
def test_moving_origin_forward_shortens_distance_by_the_step(i, rays, max_range, fraction):
    world = WORLDS[i]
    origins, angles = conditioned_rays(world, rays, max_range)
    d = world.cast_rays(origins, angles, max_range)
    hit = d < max_range
    assume(hit.any())
    origins, angles, d = origins[hit], angles[hit], d[hit]
    step = fraction * d
    moved = origins + step[:, None] * directions(angles)
    np.testing.assert_allclose(world.cast_rays(moved, angles, max_range), d - step, rtol=0, atol=TOL)


# -- 5. range and insides ----------------------------------------------------
@by_world
@settings(max_examples=30, deadline=None)
@given(rays=ray_lists, max_range=st.floats(1e-3, 10.0), turns=st.floats(-100.0, 100.0))
def test_distances_within_range_and_zero_inside_solids(i, rays, max_range, turns):
    world = WORLDS[i]
    xmin, ymin, xmax, ymax = world.bounds
    r = np.array(rays, dtype=float)
    origins = np.c_[xmin + r[:, 0] * (xmax - xmin), ymin + r[:, 1] * (ymax - ymin)]
    # points surely inside: obstacle interiors, circle centres, a wall interior point
    interior = [p.representative_point().coords[0] for p in list(world.walls) + list(world.obstacles)]
    interior = np.array(interior + [tuple(c[:2]) for c in world.circles])
    assert world.inside_solid(interior).all()
    origins = np.vstack([origins, interior])
    angles = np.r_[r[:, 2], np.linspace(-1.0, 1.0, len(interior))] + turns
    d = world.cast_rays(origins, angles, max_range)
    assert np.all((d >= 0.0) & (d <= max_range)), d
    assert np.all(d[world.inside_solid(origins)] == 0.0)
    assert np.all(d[free(world, origins)] > 0.0)
    # the dense kernel alone already returns 0 from inside a true circle
    inside_circle = raycast.cast_dense(world.circles[:, :2], turns + np.zeros(len(world.circles)),
                                       np.zeros((0, 4)), world.circles, max_range)
    assert np.all(inside_circle == 0.0)


# -- 6. batched kernels against the dense one --------------------------------
@settings(max_examples=60, deadline=None)
@given(origins=all_world_origins(), headings=headings_st, **fan_params)
def test_cast_fan_matches_dense(origins, n_beams, fov, max_range, headings):
    fans = raycast.cast_fan(GEOMETRY, origins, headings, n_beams, fov, max_range)
    assert fans.shape == (len(WORLDS), n_beams)
    for b, world in enumerate(WORLDS):
        ref = dense_fan(world, origins[b], headings[b], n_beams, fov, max_range)
        np.testing.assert_allclose(fans[b], ref, rtol=0, atol=KERNEL_TOL, err_msg=NAMES[b])


@settings(max_examples=60, deadline=None)
@given(origins=all_world_origins(), targets=st.lists(st.tuples(unit, unit), min_size=len(WORLDS),
       max_size=len(WORLDS)), turns=st.integers(-3, 3), **fan_params)
def test_cast_fan_matches_dense_for_beams_aimed_at_vertices(origins, targets, turns, n_beams, fov, max_range):
    """Headings put one beam per world exactly on a segment end: the arc edges, where
    the beam-index intervals need their float-safety padding."""
    aim = []
    for b, (world, (u, v)) in enumerate(zip(WORLDS, targets)):
        x, y = world.segments[min(int(u * len(world.segments)), len(world.segments) - 1), :2]
        beam = min(int(v * n_beams), n_beams - 1)
        bearing = math.atan2(y - origins[b, 1], x - origins[b, 0])
        aim.append(bearing - raycast.fan_angles(n_beams, fov)[beam] + 2 * math.pi * turns)
    headings = np.array(aim)
    fans = raycast.cast_fan(GEOMETRY, origins, headings, n_beams, fov, max_range)
    for b, world in enumerate(WORLDS):
        ref = dense_fan(world, origins[b], headings[b], n_beams, fov, max_range)
        np.testing.assert_allclose(fans[b], ref, rtol=0, atol=KERNEL_TOL, err_msg=NAMES[b])


@st.composite
def near_wall_pose(draw, world):
    """A pose whose centre is up to 0.1 m off a segment of ``world`` (either side)."""
    a, b = np.split(world.segments[draw(st.integers(0, len(world.segments) - 1))], 2)
    e = b - a
    n = np.array([-e[1], e[0]]) / np.hypot(*e)
    x, y = a + draw(unit) * e + draw(st.floats(-0.1, 0.1)) * n
    return (x, y, draw(st.floats(-50.0, 50.0)))


@settings(max_examples=60, deadline=None)
@given(poses=st.tuples(*(near_wall_pose(w) for w in WORLDS)).map(np.array))
def test_cast_rays_batch_matches_dense_for_ir_rays(poses):
    origins, angles = sensors.ir_rays(poses)
    got = raycast.cast_rays_batch(GEOMETRY, poses[:, :2], origins, angles, epuck.IR_MAX_RANGE)
    assert got.shape == (len(WORLDS), 8)
    for b, world in enumerate(WORLDS):
        ref = raycast.cast_dense(origins[b], angles[b], world.segments, world.circles, epuck.IR_MAX_RANGE)
        np.testing.assert_allclose(got[b], ref, rtol=0, atol=KERNEL_TOL, err_msg=NAMES[b])


# -- 7. batch independence ---------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(origins=all_world_origins(), headings=headings_st, k=st.integers(0, len(WORLDS) - 1), **fan_params)
def test_fan_of_a_world_does_not_depend_on_its_batch_mates(origins, k, n_beams, fov, max_range, headings):
    world = WORLDS[k]
    alone = raycast.BatchGeometry.from_arrays([(world.segments, world.circles)])
    solo = raycast.cast_fan(alone, origins[k : k + 1], headings[k : k + 1], n_beams, fov, max_range)[0]
    batch = raycast.cast_fan(GEOMETRY, origins, headings, n_beams, fov, max_range)[k]
    order = np.r_[k, np.delete(np.arange(len(WORLDS)), k)][::-1]  # k last, others reversed
    shuffled = raycast.BatchGeometry.from_arrays([(WORLDS[j].segments, WORLDS[j].circles) for j in order])
    last = raycast.cast_fan(shuffled, origins[order], headings[order], n_beams, fov, max_range)[-1]
    assert np.array_equal(solo, batch)
    assert np.array_equal(solo, last)


@settings(max_examples=60, deadline=None)
@given(poses=st.tuples(*(near_wall_pose(w) for w in WORLDS)).map(np.array), targets=st.lists(
       st.tuples(unit, unit), min_size=len(WORLDS), max_size=len(WORLDS)), aimed=st.booleans(), **fan_params)
def test_a_lone_fan_tests_every_pair_and_still_matches_the_batch(poses, targets, aimed, n_beams, fov, max_range):
    """One robot's fan tests every (candidate, beam) pair, a batch's only the pairs in each arc's
    beam interval: the same ranges to the bit, near walls and with beams aimed exactly at vertices."""
    origins, headings = poses[:, :2], poses[:, 2]
    if aimed:
        for b, (world, (u, v)) in enumerate(zip(WORLDS, targets)):
            x, y = world.segments[min(int(u * len(world.segments)), len(world.segments) - 1), 2:]
            beam = min(int(v * n_beams), n_beams - 1)
            headings[b] = math.atan2(y - origins[b, 1], x - origins[b, 0]) - raycast.fan_angles(n_beams, fov)[beam]
    batch = raycast.FanCaster(GEOMETRY, n_beams, fov, max_range).cast(origins, headings)
    for k, world in enumerate(WORLDS):
        alone = raycast.FanCaster(raycast.BatchGeometry.from_arrays([(world.segments, world.circles)]),
                                  n_beams, fov, max_range)
        assert np.array_equal(alone.cast(origins[k : k + 1], headings[k : k + 1])[0], batch[k]), NAMES[k]


@pytest.mark.parametrize("offset", [0.0, 1e-17, -1e-17, 2e-16, -2e-16])
def test_a_lone_fan_on_a_circle_edge_matches_the_batch(offset):
    """Origins within rounding of a true circle's edge (where "outside by its distance" and
    "inside by its power" can disagree): the lone fan falls back to the interval path, so it
    still matches the batch."""
    world = scenario("circle_room")
    cx, cy, r = world.circles[0]
    alone = raycast.FanCaster(raycast.BatchGeometry.from_arrays([(world.segments, world.circles)]), 36, 2 * math.pi, 1.0)
    batch = raycast.FanCaster(raycast.BatchGeometry.from_arrays([(world.segments, world.circles)] * 2), 36,
                              2 * math.pi, 1.0)
    for turn in np.linspace(0.0, 2 * math.pi, 400):
        origin = np.array([[cx + (r + offset) * math.cos(turn), cy + (r + offset) * math.sin(turn)]])
        heading = np.array([turn])
        both = batch.cast(np.vstack([origin, origin + 0.3]), np.r_[heading, heading])
        assert np.array_equal(alone.cast(origin, heading)[0], both[0]), (offset, turn)


@settings(max_examples=30, deadline=None)
@given(origins=all_world_origins(), headings=headings_st, seed=st.integers(0, 2**32 - 1),
       slack=st.sampled_from([0.01, 0.05, 0.3]), **fan_params)
def test_fan_caster_matches_the_stateless_fan_along_a_walk(origins, headings, seed, slack, n_beams, fov, max_range):
    """The caster keeps candidates between calls; along random walks (each world at its
    own pace, some standing still) every fan equals a fresh :func:`cast_fan` to the bit."""
    rng = np.random.default_rng(seed)
    caster = raycast.FanCaster(GEOMETRY, n_beams, fov, max_range, slack=slack)
    pace = rng.choice([0.0, 0.004, 0.03, 0.2], size=len(WORLDS))  # m per call
    for _ in range(12):
        got = caster.cast(origins, headings)
        assert np.array_equal(got, raycast.cast_fan(GEOMETRY, origins, headings, n_beams, fov, max_range))
        origins = origins + pace[:, None] * rng.normal(size=origins.shape)
        headings = headings + rng.normal(scale=0.3, size=len(headings))


@settings(max_examples=40, deadline=None)
@given(poses=st.tuples(*(near_wall_pose(w) for w in WORLDS)).map(np.array), k=st.integers(0, len(WORLDS) - 1))
def test_ir_rays_of_a_world_do_not_depend_on_its_batch_mates(poses, k):
    world = WORLDS[k]
    origins, angles = sensors.ir_rays(poses)
    alone = raycast.BatchGeometry.from_arrays([(world.segments, world.circles)])
    solo = raycast.cast_rays_batch(alone, poses[k : k + 1, :2], origins[k : k + 1], angles[k : k + 1],
                                   epuck.IR_MAX_RANGE)[0]
    batch = raycast.cast_rays_batch(GEOMETRY, poses[:, :2], origins, angles, epuck.IR_MAX_RANGE)[k]
    assert np.array_equal(solo, batch)


# -- 8. IR response ----------------------------------------------------------
@settings(max_examples=200, deadline=None)
@given(d=st.lists(st.floats(0.0, 0.2), min_size=2, max_size=50).map(sorted),
       beyond=st.floats(0.07, 1e3, exclude_min=True))
def test_ir_values_never_increase_with_distance(d, beyond):
    values = sensors.ir_values(np.array(d))
    assert np.all(np.diff(values) <= 0.0), (d, values)
    assert sensors.ir_values(0.0) == 4095.0
    assert sensors.ir_values(beyond) == 67.19
    assert sensors.ir_values(epuck.IR_MAX_RANGE) == 67.19


# -- 9. lidar beam order -----------------------------------------------------
@settings(max_examples=200, deadline=None)
@given(quarter=st.integers(1, 2500))
def test_full_circle_fan_beam_order(quarter):
    n = 4 * quarter
    a = raycast.fan_angles(n, 2 * math.pi)
    half_beam = math.pi / n * (1 + 1e-9)
    assert a.shape == (n,)
    assert np.all(np.diff(a) < 0.0)  # left to right
    np.testing.assert_allclose(np.diff(a), -2 * math.pi / n, rtol=1e-9)
    assert abs(a[n // 2]) <= half_beam  # ahead
    assert abs(a[n // 4] - math.pi / 2) <= half_beam  # left
    assert abs(a[3 * n // 4] + math.pi / 2) <= half_beam  # right
    assert abs(a[0] - math.pi) <= half_beam  # backwards
    assert np.array_equal(a[::-1], -a)  # beam n-1-i mirrors beam i exactly


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 5000), fov=st.one_of(st.just(2 * math.pi), st.floats(0.1, 2 * math.pi)))
def test_fan_angles_span_the_fov_mirror_symmetrically(n, fov):
    a = raycast.fan_angles(n, fov)
    assert np.array_equal(a[::-1], -a)
    assert a[0] <= fov / 2 and a[-1] >= -fov / 2
    assert math.isclose(a[0] - a[-1], fov * (n - 1) / n, rel_tol=1e-12, abs_tol=1e-15)


# -- 9. broad phase ----------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(origins=all_world_origins(), reach=st.floats(0.0, raycast.GRID_REACH))
def test_grid_candidates_hold_every_primitive_within_reach(origins, reach):
    """The grid's candidates are a superset of the brute-force scan's (its simple twin)."""
    worlds = np.arange(len(WORLDS))[::-1]  # any order of worlds, any subset
    centres = origins[worlds]
    (owner, seg), (c_owner, circ) = GEOMETRY.candidates(centres, worlds, reach)
    seg_idx, circ_idx = GEOMETRY.near(origins, reach)
    got_segs = set(zip(worlds[owner].tolist(), seg.tolist()))
    got_circs = set(zip(worlds[c_owner].tolist(), circ.tolist()))
    assert {(int(GEOMETRY.segment_world[i]), int(i)) for i in seg_idx} <= got_segs
    assert {(int(GEOMETRY.circle_world[i]), int(i)) for i in circ_idx} <= got_circs
    assert all(GEOMETRY.segment_world[i] == w for w, i in got_segs)  # never another world's
    assert all(GEOMETRY.circle_world[i] == w for w, i in got_circs)


@settings(max_examples=60, deadline=None)
@given(origins=all_world_origins(), far=st.floats(-3.0, 3.0))
def test_an_empty_cell_is_one_the_query_finds_empty(origins, far):
    """Grid.cell_items (Python numbers, for lone robots) lists what Grid.query lists for the same
    cell, empty or not, off the grid too (both clip to its edge cells)."""
    points = np.vstack([origins, origins + far])
    worlds = np.r_[np.arange(len(WORLDS)), np.arange(len(WORLDS))]
    (owner, seg), (c_owner, circ) = GEOMETRY.grid.query(points, worlds)
    listed = set(owner.tolist()) | set(c_owner.tolist())
    for k, ((x, y), w) in enumerate(zip(points.tolist(), worlds.tolist())):
        segs, circs = GEOMETRY.grid.cell_items(w, x, y)
        assert (len(segs) == 0 and len(circs) == 0) == (k not in listed)
        assert segs.tolist() == seg[owner == k].tolist() and circs.tolist() == circ[c_owner == k].tolist()
    for bad in ([np.nan, 0.5], [0.5, np.inf], [-np.inf, np.nan]):  # a diverged robot: the cell query's, no error
        with np.errstate(invalid="ignore"):
            (owner, seg), (c_owner, circ) = GEOMETRY.grid.query(np.array([bad]), np.array([0]))
        segs, circs = GEOMETRY.grid.cell_items(0, *bad)
        assert segs.tolist() == seg.tolist() and circs.tolist() == circ.tolist()


@settings(max_examples=60, deadline=None)
@given(origins=all_world_origins(), turn=st.floats(-math.pi, math.pi), spread=st.floats(0.0, 0.025))
def test_one_robots_rays_are_its_row_of_a_batch_cast(origins, turn, spread):
    """cast_lone (one robot's rays against its grid cell's candidates, on Python numbers) gives the
    ranges to the bit that the same robot gets as one row of a batch cast (the pair-expanding path),
    for robots in free space and robots 0-6 cm from a wall, an obstacle's edge or a circle (inside
    some circles too)."""
    n = len(WORLDS)
    rng = np.random.default_rng(int(1e6 * (turn + 4)))
    near = []
    for w in WORLDS:
        a, b = np.split(w.segments[rng.integers(len(w.segments))], 2)
        near.append(a + rng.random() * (b - a) + rng.uniform(-0.06, 0.06, 2))
    for w in (w for w in WORLDS if len(w.circles)):
        x, y, r = w.circles[rng.integers(len(w.circles))]
        near.append(np.array([x, y]) + (r + rng.uniform(-0.03, 0.06)) * np.array([np.cos(turn), np.sin(turn)]))
    worlds = np.r_[np.arange(n), np.arange(n), [k for k, w in enumerate(WORLDS) if len(w.circles)]]
    m = len(worlds)
    origins = np.vstack([origins, near])[:, None, :] + rng.uniform(-spread, spread, (m, 8, 2))  # rays off the centre
    angles = turn + rng.uniform(-math.pi, math.pi, (m, 8))
    centres = origins.mean(axis=1)
    reach = 0.07 + np.max(np.hypot(*(origins - centres[:, None, :]).transpose(2, 0, 1)))
    assert reach <= raycast.GRID_REACH  # the grid cell's candidates serve every ray
    batch = raycast.cast_rays_batch(GEOMETRY, centres, origins, angles, 0.07, worlds, reach)
    for k, w in enumerate(worlds.tolist()):
        segs, circs = GEOMETRY.grid.cell_items(w, *centres[k].tolist())
        alone = raycast.cast_lone(GEOMETRY, segs, circs, origins[k].tolist(), angles[k], 0.07)
        assert np.array(alone).tobytes() == batch[k].tobytes()
    assert (batch[n:] < 0.07).any()  # some rays hit


@pytest.mark.parametrize("segment", [(0.1, 0.2, 0.5, -0.3), (0.3, 0.3, 0.3, 0.3), (0.0, 0.0, 1e-200, 0.0),
                                     (float("nan"), 0.0, 1.0, 1.0)])
def test_point_segment_offset_of_one_segment_as_numbers_is_that_of_arrays(segment):
    """One segment given as Python numbers (the lone coverage window) takes a path without masks:
    the same offsets to the bit as the segment given as arrays, degenerate and NaN ones included."""
    rng = np.random.default_rng(1)
    px, py = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, (5, 1))
    as_numbers = raycast.point_segment_offset(px, py, *segment)
    as_arrays = raycast.point_segment_offset(px, py, *(np.array([[v]]) for v in segment))
    for a, b in zip(as_numbers, as_arrays):
        assert a.shape == b.shape == (5, 7) and a.tobytes() == b.tobytes()
