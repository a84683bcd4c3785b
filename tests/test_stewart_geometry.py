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


def _without(d, *path):
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in d.items()}
    if len(path) == 1:
        del d[path[0]]
    else:
        del d[path[0]][path[1]]
    return d


# each bad geometry, and the exact line a user reads (issue 31: these messages had no test)
_RING = "radius, pair_angles_deg, half_spread_deg"
BAD_GEOMETRIES = [
    (lambda d: [1, 2], r"^geometry must be a mapping of fields, got list$"),
    (lambda d: {**d, "legmin": 1}, r"^geometry: unknown key 'legmin'; did you mean 'leg_min'\?$"),
    (lambda d: {**d, "base": {**d["base"], "radiuss": 1}},
     r"^base: unknown key 'radiuss'; did you mean 'radius'\?$"),
    (lambda d: {**d, "tool": {**d["tool"], "spread": 1}},
     r"^tool: unknown key 'spread'; did you mean 'half_spread_deg'\?$"),
    (lambda d: _without(d, "base"),
     rf"^geometry needs base_points \(six \[x, y, z\] rows\) or base: \{{{_RING}\}}$"),
    (lambda d: _without(d, "tool"),
     rf"^geometry needs tool_points \(six \[x, y, z\] rows\) or tool: \{{{_RING}\}}$"),
    (lambda d: _without(d, "base", "radius"), r"^base\.radius is missing; give radius, "
     r"pair_angles_deg and half_spread_deg, or base_points \(six \[x, y, z\] rows\)$"),
    (lambda d: {**d, "base": {**d["base"], "radius": -0.1}}, r"^base\.radius must be > 0, got -0\.1$"),
    (lambda d: {**d, "tool": {**d["tool"], "half_spread_deg": "wide"}},
     r"^tool\.half_spread_deg must be a number, got 'wide'$"),
    (lambda d: {**d, "tool": {**d["tool"], "pair_angles_deg": [60, 180]}},
     r"^tool\.pair_angles_deg must be a list of 3 angles \[deg\], got \[60, 180\]$"),
    (lambda d: {**d, "base": {**d["base"], "pair_angles_deg": [0, 120, "x"]}},
     r"^base\.pair_angles_deg\[2\] must be a number, got 'x'$"),
    (lambda d: {**d, "base_points": "six"}, r"^base_points must be six \[x, y, z\] rows \[m\], "
     r"got 'six'$"),
    (lambda d: {**d, "tool_points": [[0, 0, 0]] * 5},
     r"^tool_points must be six finite \[x, y, z\] rows \[m\], got shape \(5, 3\)$"),
    (lambda d: {**d, "base_points": [[0.1 * k, 0, 0] for k in range(5)] + [[0.1, 0, 0]]},
     r"^base_points: points 2 and 6 coincide; the six attachment points must be distinct$"),
    (lambda d: _without(d, "speed_max"),
     r"^geometry field speed_max is missing \(in metres, m/s for speed_max\)$"),
    (lambda d: {**d, "leg_min": True}, r"^leg_min must be a number, got True$"),
    (lambda d: {**d, "stroke": float("inf")}, r"^stroke must be finite, got inf$"),
    (lambda d: {**d, "speed_max": 0}, r"^speed_max must be > 0, got 0$"),
    (lambda d: {**d, "cond_max": 0.5}, r"^cond_max must be >= 1 \(a condition number\), got 0\.5$"),
    (lambda d: {**d, "actuator_tau": -1}, r"^actuator_tau must be >= 0, got -1$"),
    (lambda d: {**d, "feedback_noise": -1e-3}, r"^feedback_noise must be >= 0, got -0\.001$"),
    (lambda d: {**d, "leg_min": 0.01, "stroke": 0.01}, r"^home_height: auto cannot put every "
     r"leg at mid-stroke \(the joints are further apart than leg_min \+ stroke/2\); check the "
     r"radii$"),
    (lambda d: {**d, "home_height": 0.5}, r"^home_height 0\.5 m puts leg1 at q = \d+\.\d mm, "
     r"outside \[0, 50\] mm; fix home_height or leg_min$"),
    (lambda d: {**d, "home_height": -0.1}, r"^home_height must be > 0, got -0\.1$"),
]


@pytest.mark.parametrize("make, match", BAD_GEOMETRIES)
def test_each_bad_geometry_says_what_to_fix(make, match):
    with pytest.raises(InputError, match=match):
        geometry_from_dict(make(_base_dict()))


def test_zero_lag_and_noise_are_allowed_and_defaults_are_documented():
    g = geometry_from_dict({**_base_dict(), "actuator_tau": 0, "feedback_noise": 0})
    assert (g.actuator_tau, g.feedback_noise) == (0.0, 0.0)
    g = geometry_from_dict(_base_dict(), "mine.yaml")
    assert (g.cond_max, g.actuator_tau, g.feedback_noise, g.name) == (100.0, 0.05, 0.0, "stewart")
    assert g.source == "mine.yaml"
    auto = geometry_from_dict({**_base_dict(), "home_height": " Auto "})
    assert auto.home_height == pytest.approx(geometry_from_dict(_base_dict()).home_height)
    assert ik(auto, auto.home).q == pytest.approx(np.full(6, 0.025), abs=1e-12)


def test_singularity_note_says_what_kind_and_what_to_do():
    import dataclasses
    import re
    import warnings

    from _stewart_util import similar_hexagon

    from shiplift_cli.errors import ShipliftWarning
    from shiplift_cli.stewart import jinv_condition
    from shiplift_cli.stewart._config import singularity_note

    g = load_geometry()
    assert singularity_note(g) is None                       # the stand-in is well conditioned
    c = float(jinv_condition(g, g.home))
    near = singularity_note(dataclasses.replace(g, cond_max=1.0))
    assert near == (f"the home pose is near-singular: cond(J_inv) = {c:.3g} > cond_max 1, so "
                    "small leg errors give large pose errors there and forward kinematics "
                    "started at home cannot move in some directions; 'stewart fk' retries from "
                    "turned starts, or give --initial-pose near the motion; 'stewart workspace' "
                    "and 'ik' refuse poses where cond > cond_max")
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        flat = similar_hexagon(0.75, crown=0.0, cond_max=100.0)   # planar: singular everywhere
        crowned = similar_hexagon(0.75, crown=0.02, cond_max=100.0)
    notes = [str(w.message) for w in seen if issubclass(w.category, ShipliftWarning)]
    assert len(notes) == 2 and notes == [singularity_note(flat), singularity_note(crowned)]
    head = (r"^the home pose is singular: cond\(J_inv\) = \S+ > cond_max 100, so small leg "
            r"errors give large pose errors there and forward kinematics started at home cannot "
            r"move in some directions; the tool points are 0\.75 x the base points \(similar "
            r"hexagons\), so at home every leg line passes through one point; ")
    tail = r"; 'stewart workspace' and 'ik' refuse poses where cond > cond_max$"
    assert re.match(head + r"J_inv is singular in every pose tried too \(architecturally "
                    r"singular, as planar similar hexagons are\): leg lengths do not determine "
                    r"the pose" + tail, notes[0]), notes[0]
    assert re.match(head + r"'stewart fk' retries from turned starts, or give --initial-pose "
                    r"near the motion" + tail, notes[1]), notes[1]
    with pytest.warns(ShipliftWarning, match=r"^mine\.yaml: the home pose is near-singular"):
        geometry_from_dict({**_base_dict(), "cond_max": 1.0}, "mine.yaml")
