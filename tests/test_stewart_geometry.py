import numpy as np
import pytest

from shiplift_cli.errors import FileFormatError, InputError
from shiplift_cli.stewart import geometry_from_dict, ik, load_geometry


def _base_dict():
    return {"base": {"radius": 0.1, "pair_angles_deg": [0, 120, 240], "half_spread_deg": 12},
            "tool": {"radius": 0.075, "pair_angles_deg": [60, 180, 300], "half_spread_deg": 12},
            "leg_min": 0.118, "stroke": 0.05, "speed_max": 0.032}


def test_default_geometry_is_the_documented_stand_in():
    g = load_geometry()
    assert "stand-in" in g.name
    assert np.allclose(np.linalg.norm(g.base_points[:, :2], axis=1), 0.100)
    assert np.allclose(np.linalg.norm(g.tool_points[:, :2], axis=1), 0.075)
    assert (g.leg_min, g.stroke, g.speed_max) == (0.118, 0.05, 0.032)
    # home height puts every leg at mid-stroke
    assert np.allclose(ik(g, g.home).q, 0.025, atol=1e-12)
    # each leg joins its base joint to the nearest tool joint: all legs equally long at home
    assert np.ptp(ik(g, g.home).L) < 1e-12


def test_points_given_directly_match_the_ring_form():
    g = load_geometry()
    d = {"base_points": g.base_points.tolist(), "tool_points": g.tool_points.tolist(),
         "leg_min": 0.118, "stroke": 0.05, "speed_max": 0.032}
    g2 = geometry_from_dict(d)
    assert np.isclose(g2.home_height, g.home_height)


@pytest.mark.parametrize("change, field", [
    ({"leg_min": 0}, "leg_min"),
    ({"leg_min": -0.1}, "leg_min"),
    ({"stroke": 0}, "stroke"),
    ({"stroke": "long"}, "stroke"),
    ({"speed_max": float("nan")}, "speed_max"),
    ({"base_points": [[0, 0, 0]] * 6}, "base_points"),
    ({"tool_points": [[0, 0, 0]] * 5}, "tool_points"),
    ({"home_height": 0.5}, "home_height"),
    ({"cond_max": 0.5}, "cond_max"),
])
def test_validation_names_the_bad_field(change, field):
    d = _base_dict()
    d.update(change)
    with pytest.raises(InputError, match=field):
        geometry_from_dict(d)


def test_missing_field_is_named():
    d = _base_dict()
    del d["stroke"]
    with pytest.raises(InputError, match="stroke"):
        geometry_from_dict(d)
    d = _base_dict()
    del d["tool"]["radius"]
    with pytest.raises(InputError, match=r"tool\.radius"):
        geometry_from_dict(d)


def test_file_errors(tmp_path):
    with pytest.raises(FileFormatError, match="no such geometry"):
        load_geometry(tmp_path / "nope.yaml")
    p = tmp_path / "bad.yaml"
    p.write_text("base: [unclosed\n")
    with pytest.raises(FileFormatError, match="not valid YAML"):
        load_geometry(p)
    p.write_text("leg_min: 0.1\nstroke: 0.05\nspeed_max: 0.03\n")
    with pytest.raises(InputError, match=str(p)):
        load_geometry(p)
