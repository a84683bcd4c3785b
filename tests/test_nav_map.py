"""Nav2 map_server YAML + PGM reading and writing, grid geometry, and the shipped port."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _navmaps import room

from shiplift_cli.errors import FileFormatError, InputError
from shiplift_cli.nav import (
    Area,
    GridGeometry,
    OccupancyMap,
    build_port_map,
    inflate,
    load_map,
    load_uiabot,
    occupancy_from_image,
    read_pgm,
    save_map,
)


def _random_map(rng, shape=(37, 53), origin=(-1.25, 2.5, 0.0)):
    data = rng.choice(np.array([0, 100, -1], np.int8), size=shape, p=[0.6, 0.3, 0.1])
    areas = {"a": Area("a", (0.5, 3.0, 1.0), (0.0, 2.6, 1.0, 3.4), "note"), "b": Area("b", (1.0, 3.1, 0.0))}
    return OccupancyMap(data, GridGeometry(shape, 0.05, origin), areas, "r")


def test_yaml_pgm_round_trip(tmp_path):
    m = _random_map(np.random.default_rng(1))
    img = save_map(m, tmp_path / "m.yaml")
    assert img.name == "m.pgm" and img.exists()
    back = load_map(tmp_path / "m.yaml")
    np.testing.assert_array_equal(back.data, m.data)
    assert back.resolution == m.resolution and back.grid.origin == m.grid.origin
    assert back.areas["a"] == m.areas["a"] and back.areas["b"].pose == (1.0, 3.1, 0.0)
    # the PGM is Nav2 map_saver's trinary image, row 0 at the top (the map's highest y)
    raw = read_pgm(img)
    assert set(np.unique(raw)) <= {0, 205, 254}
    np.testing.assert_array_equal(raw[-1] == 0, m.data[0] == 100)


def test_nav2_pixel_rules():
    v = np.array([[0, 50, 100, 205, 254, 255]], np.uint8)
    # p = (255 - v) / 255: 1.0, 0.80, 0.61, 0.196, 0.004, 0
    np.testing.assert_array_equal(occupancy_from_image(v)[0], [100, 100, -1, -1, 0, 0])
    np.testing.assert_array_equal(occupancy_from_image(v, negate=True)[0], [0, -1, -1, 100, 100, 100])
    sc = occupancy_from_image(v, mode="scale")[0]
    assert sc[0] == 100 and sc[-1] == 0 and 1 <= sc[2] <= 99
    raw = occupancy_from_image(np.array([[0, 40, 100, 200]], np.uint8), mode="raw")[0]
    np.testing.assert_array_equal(raw, [0, 40, 100, -1])
    rgba = np.zeros((1, 2, 4), np.uint8)
    rgba[..., 3] = [255, 0]
    np.testing.assert_array_equal(occupancy_from_image(rgba)[0], [100, -1])
    # the image's first row is the map's top row
    two = np.array([[0], [254]], np.uint8)
    np.testing.assert_array_equal(occupancy_from_image(two)[:, 0], [0, 100])


def test_ascii_pgm_and_png(tmp_path):
    (tmp_path / "a.pgm").write_bytes(b"P2\n# comment\n3 2\n15\n0 15 15\n15 15 0\n")
    img = read_pgm(tmp_path / "a.pgm")
    np.testing.assert_array_equal(img, [[0, 255, 255], [255, 255, 0]])
    (tmp_path / "a.yaml").write_text("image: a.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n"
                                     "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    m = load_map(tmp_path / "a.yaml")
    np.testing.assert_array_equal(m.data, [[0, 0, 100], [100, 0, 0]])
    from PIL import Image

    Image.fromarray(np.array([[0, 254], [254, 254]], np.uint8)).save(tmp_path / "b.png")
    (tmp_path / "b.yaml").write_text("image: b.png\nresolution: 0.05\norigin: [1.0, 2.0, 0.0]\n")
    mb = load_map(tmp_path / "b.yaml")
    np.testing.assert_array_equal(mb.data, [[0, 0], [100, 0]])


@pytest.mark.parametrize("text, msg", [
    ("resolution: 0.05\norigin: [0, 0, 0]\n", "image"),
    ("image: x.pgm\norigin: [0, 0, 0]\n", "resolution"),
    ("image: x.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "resolution must be > 0"),
    ("image: x.pgm\nresolution: 0.05\norigin: 3\n", "origin"),
    ("image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nmode: fancy\n", "mode"),
    ("image: x.pgm\nresolution: 0.05\norigin: [0, 0]\n", "3 numbers"),
    ("image: missing.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n", "no such file"),
    ("image: [unclosed\n", "not valid YAML"),
    ("image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: maybe\n", "negate"),
    ("image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nfree_thresh: 0.9\n", "free_thresh"),
])
def test_bad_map_yaml(tmp_path, text, msg):
    (tmp_path / "m.yaml").write_text(text)
    with pytest.raises(FileFormatError, match=msg):
        load_map(tmp_path / "m.yaml")


def test_bad_pgm(tmp_path):
    (tmp_path / "x.pgm").write_bytes(b"P5\n4 4\n255\nab")
    (tmp_path / "m.yaml").write_text("image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(FileFormatError, match="truncated"):
        load_map(tmp_path / "m.yaml")
    (tmp_path / "x.pgm").write_bytes(b"GIF89a....")
    with pytest.raises(FileFormatError, match="not a PGM"):
        load_map(tmp_path / "m.yaml")
    with pytest.raises(FileFormatError, match="no such map file"):
        load_map(tmp_path / "none.yaml")


def test_grid_geometry_round_trip_with_rotated_origin():
    g = GridGeometry((40, 60), 0.05, (1.0, -2.0, 0.4))
    rng = np.random.default_rng(0)
    rc = np.stack([rng.integers(0, 40, 100), rng.integers(0, 60, 100)], -1)
    np.testing.assert_array_equal(g.cell_from_world(g.world_from_cell(rc)), rc)
    # cell (0, 0)'s centre is half a cell along the rotated axes from the origin
    c, s = math.cos(0.4), math.sin(0.4)
    np.testing.assert_allclose(g.world_from_cell([0, 0]), [1.0 + 0.025 * (c - s), -2.0 + 0.025 * (s + c)])


def test_with_obstacles_draws_shapes():
    from shiplift_cli.nav import Box, Circle

    m = room()
    m2 = m.with_obstacles([Circle(1.0, 1.0, 0.2), Box(3.0, 1.5, 0.4, 0.2, math.pi / 2)])
    added = m2.occupied() & ~m.occupied()
    area = added.sum() * m.resolution ** 2
    assert area == pytest.approx(math.pi * 0.04 + 0.08, rel=0.2)
    rc = m.grid.cell_from_world([[1.0, 1.0], [3.0, 1.65], [3.15, 1.5]])
    assert added[rc[0][0], rc[0][1]] and added[rc[1][0], rc[1][1]] and not added[rc[2][0], rc[2][1]]
    assert not m.occupied()[rc[0][0], rc[0][1]]  # the original is unchanged


def test_shipped_port_is_the_builder_output():
    m = load_map("port")
    np.testing.assert_array_equal(m.data, build_port_map().data)
    assert m.shape == (300, 400) and m.resolution == 0.02
    assert set(m.areas) >= {"home", "pickup", "bricks", "corridor", "shore", "drop", "dock"}


def test_port_areas_make_sense():
    m = load_map("port")
    bot = load_uiabot()
    cm = inflate(m, bot.footprint_radius)
    for name in ("home", "pickup", "corridor", "shore"):
        assert cm.cost_at(m.areas[name].pose[:2]) < 253, name
    from shiplift_cli.nav import PORT_OBSTACLE_SPOTS, plan

    route = np.vstack([plan(cm, m.areas[a].pose, m.areas[b].pose).xy
                       for a, b in (("home", "pickup"), ("pickup", "shore"))])
    for name, spot in PORT_OBSTACLE_SPOTS.items():  # free, and on the demo's route
        assert cm.cost_at(spot) < 253 and np.hypot(*(route - spot).T).min() < 0.3, name
    # bricks within the ViperX's reach (~0.75 m) of the arm base at the pick-up pose
    x, y, yaw = m.areas["pickup"].pose
    arm = np.array([x, y]) + bot.H_base_arm[0, 3] * np.array([math.cos(yaw), math.sin(yaw)])
    bx0, by0, bx1, by1 = m.areas["bricks"].rect
    corners = np.array([[bx0, by0], [bx1, by0], [bx0, by1], [bx1, by1]])
    assert np.hypot(*(corners - arm).T).max() < 0.75
    # the drop zone is in front of the shore pose and near the dock (WidowX base)
    dx0, dy0, dx1, dy1 = m.areas["drop"].rect
    sx, sy, syaw = m.areas["shore"].pose
    assert abs(syaw + math.pi / 2) < 1e-6 and dy1 < sy
    dock = m.areas["dock"].pose
    assert np.hypot((dx0 + dx1) / 2 - dock[0], (dy0 + dy1) / 2 - dock[1]) < 0.65


def test_area_lookup_error():
    with pytest.raises(InputError, match="has no area 'nowhere'"):
        load_map("port").area("nowhere")
