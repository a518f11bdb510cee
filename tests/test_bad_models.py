"""Table-driven bad model files (issue 14): every mistake is an MbkinError naming the file,
the line and the field, never a raw TypeError, OverflowError, UnicodeDecodeError or
RecursionError.

Each case edits the shipped fourbar model (one substitution of its text) and loads it.
"""

import re

import pytest

import mbkin
from mbkin import MbkinError
from mbkin.models import model_path

FOURBAR = model_path("fourbar").read_text()
HUGE = "1" + "0" * 400


def _first(pattern, repl):
    return lambda text: re.sub(pattern, repl, text, count=1, flags=re.M)


def _append(extra):
    return lambda text: text + "\n" + extra + "\n"


BAD_VALUES = [  # (label, TOML value text)
    ("list_str", '["revolute"]'), ("table", "{a = 1}"), ("int", "3"), ("float", "1.5"),
    ("bool", "true"), ("date", "1979-05-27"), ("empty_list", "[]"), ("huge", HUGE),
    ("nan", "nan"), ("inf", "inf"), ("empty_str", '""'), ("nested", "[[1, 2], [3]]"),
]

# (field label, regex of the line to edit, replacement template with {v}, field name word,
#  value labels to skip because they are valid there)
FIELDS = [
    ("name", r'^name = "fourbar"$', "name = {v}", "name", ()),
    ("description", r"^description = .*$", "description = {v}", "description", ("empty_str",)),
    ("body.name", r'^name = "crank"$', "name = {v}", "name", ()),
    ("body.position", r"^position = \[0.0, 0.0, 0.0\]$", "position = {v}", "position", ()),
    ("body.rotation", r"^rotation = \{ axis = \[0.0, 0.0, 1.0\], angle_deg = 30.0 \}$",
     "rotation = {v}", "rotation", ()),
    ("body.rotation.axis", r"^rotation = \{ axis = \[0.0, 0.0, 1.0\], angle_deg = 30.0 \}$",
     "rotation = { axis = {v}, angle_deg = 30.0 }", "rotation", ()),
    ("body.rotation.angle", r"^rotation = \{ axis = \[0.0, 0.0, 1.0\], angle_deg = 30.0 \}$",
     "rotation = { axis = [0.0, 0.0, 1.0], angle_deg = {v} }", "rotation", ("int", "float")),
    ("joint.name", r'^name = "A"$', "name = {v}", "name", ()),
    ("joint.type", r'^type = "revolute"$', "type = {v}", "type", ()),
    ("joint.body_i", r'^body_i = "ground"$', "body_i = {v}", "body_i", ()),
    ("joint.body_j", r'^body_j = "crank"$', "body_j = {v}", "body_j", ()),
    ("joint.point_i", r"^point_i = \[0.0, 0.0, 0.0\]$", "point_i = {v}", "point_i", ()),
    ("joint.axis_j", r"^axis_j = \[0.0, 0.0, 1.0\]$", "axis_j = {v}", "axis_j", ()),
    ("driver.joint", r'^joint = "A"$', "joint = {v}", "joint", ()),
    ("driver.polynomial", r"^polynomial = .*$", "polynomial = {v}", "polynomial", ()),
    ("point.name", r'^name = "coupler_point"$', "name = {v}", "name", ()),
    ("point.body", r'^body = "coupler"$', "body = {v}", "body", ()),
    ("point.position", r"^position = \[0.175, 0.1, 0.0\]$", "position = {v}", "position", ()),
    ("analysis.duration", r"^duration = 1.0$", "duration = {v}", "duration", ("int", "float")),
    ("analysis.steps", r"^steps = 200$", "steps = {v}", "steps", ("int",)),
    ("analysis.point", r'^point = "coupler_point"$', "point = {v}", "point", ()),
]


def _field_cases():
    out = []
    for label, pattern, template, word, valid in FIELDS:
        for vlabel, value in BAD_VALUES:
            if vlabel in valid:
                continue
            if vlabel in ("nan", "inf") and word in ("name", "description", "type", "body_i",
                                                     "body_j", "joint", "body", "point"):
                vlabel, value = vlabel, f'["{value}"]'
            out.append(pytest.param(_first(pattern, template.replace("{v}", value)), word,
                                    id=f"{label}-{vlabel}"))
    return out


OTHER = [
    ("unknown_top", _append("colour = 3"), "colour"),
    ("unknown_body_key", _first(r'^name = "crank"$', 'name = "crank"\nmass = 1.0'), "mass"),
    ("both_ep_rotation", _first(r'^name = "crank"$', 'name = "crank"\nep = [1.0, 0, 0, 0]'),
     "rotation"),
    ("ep_not_unit", _first(r"^rotation = \{ axis = \[0.0, 0.0, 1.0\], angle_deg = 30.0 \}$",
                           "ep = [2.0, 0, 0, 0]"), "norm 2"),
    ("zero_rotation_axis", _first(r"axis = \[0.0, 0.0, 1.0\], angle_deg = 30.0",
                                  "axis = [0.0, 0.0, 0.0], angle_deg = 30.0"), "rotation"),
    ("body_twice", _first(r'^name = "coupler"$', 'name = "crank"'), "name"),
    ("ground_body", _first(r'^name = "crank"$', 'name = "ground"'), "name"),
    ("joint_twice", _first(r'^name = "B"$', 'name = "A"'), "name"),
    ("unknown_type", _first(r'^type = "revolute"$', 'type = "hinge"'), "type"),
    ("missing_axis", _first(r"^axis_i = \[0.0, 0.0, 1.0\]\n", ""), "axis_i"),
    ("zero_axis", _first(r"^axis_i = \[0.0, 0.0, 1.0\]$", "axis_i = [0.0, 0.0, 0.0]"), "axis_i"),
    ("driver_unknown_joint", _first(r'^joint = "A"$', 'joint = "Z"'), "joint"),
    ("driver_both", _first(r"^polynomial = .*$", "polynomial = [0.0]\nsine = {amplitude = 1, "
                           "frequency = 1}"), "polynomial"),
    ("sine_missing", _first(r"^polynomial = .*$", "sine = {amplitude = 1}"), "sine"),
    ("sine_str", _first(r"^polynomial = .*$", 'sine = {amplitude = "a", frequency = 1}'), "sine"),
    ("sine_huge", _first(r"^polynomial = .*$", f"sine = {{amplitude = {HUGE}, frequency = 1}}"),
     "sine"),
    ("point_twice", _first(r'^name = "crank_pin"$', 'name = "coupler_point"'), "name"),
    ("analysis_order_5", _first(r"^steps = 200$", "steps = 200\norder = 5"), "order"),
    ("analysis_order_str", _first(r"^steps = 200$", 'steps = 200\norder = "4"'), "order"),
    ("analysis_steps_1e11", _first(r"^steps = 200$", "steps = 100000000000"), "steps"),
    ("analysis_not_table", lambda t: t.replace("[analysis]\n", "analysis = 3\n[x]\n"),
     "analysis"),
    ("body_not_table_array", lambda t: "body = 3\n" + t.split("[[body]]", 1)[0], "body"),
    ("weld_frame_rows", lambda t: t.replace('type = "revolute"', 'type = "weld"', 1)
     .replace("axis_i = [0.0, 0.0, 1.0]\n", "frame_i = [[1, 0, 0]]\n", 1)
     .replace("axis_j = [0.0, 0.0, 1.0]\n", "", 1), "frame_i"),
    ("distance_negative", lambda t: t.replace('type = "revolute"', 'type = "distance"', 1)
     .replace("axis_i = [0.0, 0.0, 1.0]\n", "length = -1.0\n", 1)
     .replace("axis_j = [0.0, 0.0, 1.0]\n", "", 1), "length"),
    ("bad_toml", lambda t: t + "\n[[body]\n", "TOML"),
    ("no_bodies", lambda t: 'name = "x"\n', "bodies"),
]


def _load(tmp_path, text, data=None):
    f = tmp_path / "bad.toml"
    if data is None:
        f.write_text(text)
    else:
        f.write_bytes(data)
    return f


def _check(f, word):
    with pytest.raises(MbkinError) as info:
        mbkin.load_mechanism(f)
    msg = str(info.value)
    assert str(f) in msg, msg
    assert word in msg, msg
    return msg


@pytest.mark.parametrize("edit, word", _field_cases())
def test_bad_field_value(tmp_path, edit, word):
    text = edit(FOURBAR)
    assert text != FOURBAR   # the edit applied
    msg = _check(_load(tmp_path, text), word)
    assert re.search(re.escape(str(tmp_path / "bad.toml")) + r":\d+", msg), msg   # the line


@pytest.mark.parametrize("label, edit, word", OTHER, ids=[o[0] for o in OTHER])
def test_bad_model_structure(tmp_path, label, edit, word):
    text = edit(FOURBAR)
    assert text != FOURBAR
    _check(_load(tmp_path, text), word)


def test_field_error_gives_the_line(tmp_path):
    f = _load(tmp_path, _first(r'^type = "revolute"$', 'type = ["revolute"]')(FOURBAR))
    line = 1 + next(n for n, s in enumerate(f.read_text().splitlines()) if s.startswith("type"))
    msg = _check(f, "type")
    assert f"{f}:{line}:" in msg and "list" in msg and "joint" in msg, msg


@pytest.mark.parametrize("data", [b"\xff\xfe n\x00a\x00", "name = 'é'\n".encode("latin-1"),
                                  FOURBAR.encode() + b"\n# \xc3\x28\n"],
                         ids=["utf16_bom", "latin1", "bad_tail"])
def test_non_utf8_file(tmp_path, data):
    msg = _check(_load(tmp_path, None, data), "UTF-8")
    assert re.search(r":\d+:", msg)


@pytest.mark.parametrize("depth", [2000, 100000])
@pytest.mark.parametrize("kind", ["array", "table"])
def test_deep_nesting(tmp_path, depth, kind):
    if kind == "array":
        text = "x = " + "[" * depth + "]" * depth + "\n"
    else:
        text = "x = " + "{a = " * depth + "1" + "}" * depth + "\n"
    _check(_load(tmp_path, text), "nested")


def test_beyond_float_range_in_vector(tmp_path):
    f = _load(tmp_path, _first(r"^position = \[0.0, 0.0, 0.0\]$",
                               f"position = [{HUGE}, 0.0, 0.0]")(FOURBAR))
    msg = _check(f, "position")
    assert "float range" in msg


# --- second fuzz (issue 14) -------------------------------------------------------------------

SINE = r"^polynomial = .*$"
FUZZ = [
    ("sine_frequency_nan", _first(SINE, "sine = {amplitude = 1.0, frequency = nan}"),
     "sine.frequency"),
    ("sine_amplitude_str", _first(SINE, 'sine = {amplitude = "1", frequency = 1.0}'),
     "sine.amplitude"),
    ("sine_phase_bool", _first(SINE, "sine = {amplitude = 1.0, frequency = 1.0, phase = true}"),
     "sine.phase"),
    ("sine_frequency_overflows", _first(SINE, "sine = {amplitude = 1.0, frequency = 1e300}"),
     "sine.frequency"),
    ("position_1e308", _first(r"^position = \[0.0, 0.0, 0.0\]$", "position = [1e308, 0.0, 0.0]"),
     "position"),
    ("point_i_1e10", _first(r"^point_i = \[0.0, 0.0, 0.0\]$", "point_i = [1e10, 0.0, 0.0]"),
     "point_i"),
    ("named_point_1e10", _first(r"^position = \[0.175, 0.1, 0.0\]$",
                                "position = [0.175, 1e10, 0.0]"), "position"),
    ("angle_deg_1e300", _first(r"angle_deg = 30.0", "angle_deg = 1e300"), "angle_deg"),
    ("duration_huge", _first(r"^duration = 1.0$", "duration = 1e300"), "duration"),
    ("duration_denormal", _first(r"^duration = 1.0$", "duration = 5e-324"), "duration"),
    ("name_newline", lambda t: t.replace('name = "crank_pin"', 'name = "crank\\npin"', 1),
     "control"),   # a TOML escape: the name holds a newline (a broken CSV header)
    ("name_tab", lambda t: t.replace('name = "crank"', 'name = "cr\\tank"', 1), "control"),
]


@pytest.mark.parametrize("label, edit, word", FUZZ, ids=[f[0] for f in FUZZ])
def test_fuzz_model_cases(tmp_path, label, edit, word):
    text = edit(FOURBAR)
    assert text != FOURBAR
    _check(_load(tmp_path, text), word)


def test_axis_near_float_max_in_a_model(tmp_path):
    # not refused: an axis of any length is normalised (scaled first: no overflow to a zero axis)
    f = _load(tmp_path, _first(r"^axis_i = \[0.0, 0.0, 1.0\]$", "axis_i = [0.0, 0.0, 1e308]")(FOURBAR))
    m = mbkin.load_mechanism(f)
    assert list(m.joints["A"].axis_i) == [0.0, 0.0, 1.0]


def test_directory_is_not_a_model(tmp_path):
    with pytest.raises(MbkinError, match="directory"):
        mbkin.load_mechanism(tmp_path)
