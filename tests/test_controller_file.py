"""The controller file (docs/controller-format.md): bit-exact round trips and bad files."""

from __future__ import annotations

import json

import numpy as np
import pytest

import fdcontrol
from fdcontrol import _core
from fdcontrol.analysis.sampled_loop import discrete_controller
from fdcontrol.controller_file import (
    ControllerFile,
    CusumSettings,
    Signal,
    load_controller,
    parse_controller,
    save_controller,
)
from fdcontrol.errors import ControllerFileError
from fdcontrol.runtime.observer import ObserverController


def random_controller(seed: int = 0, n: int = 4, nu: int = 2, ny: int = 3, nr: int = 2):
    rng = np.random.default_rng(seed)
    m = {
        "a": rng.normal(size=(n, n)) - 3 * np.eye(n),
        "b_u": rng.normal(size=(n, nu)),
        "b_y": rng.normal(size=(n, ny)),
        "c": rng.normal(size=(nu, n)),
        "d": rng.normal(size=(nu, ny)),
        "c_r": rng.normal(size=(nr, n)),
        "d_ru": rng.normal(size=(nr, nu)),
        "d_ry": rng.normal(size=(nr, ny)),
    }
    # Awkward doubles: subnormal, negative zero, a huge one, 1/3. (The largest finite double
    # itself overflows the fused step matrix of the discrete form, which the reader refuses:
    # see test_a_discrete_form_whose_step_matrix_overflows_is_refused.)
    m["a"][0, -1] = 5e-324
    m["b_y"][-1, -1] = -0.0
    m["c"][0, 0] = 1.2345678901234567e300
    m["d"][-1, 0] = 1.0 / 3.0
    return ObserverController(**m)


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def assert_bit_equal(a: np.ndarray, b: np.ndarray) -> None:
    assert a.shape == b.shape
    np.testing.assert_array_equal(bits(a), bits(b))


def test_save_then_load_is_bit_exact_with_every_part(tmp_path):
    k = random_controller()
    cusum = [CusumSettings(mu0=0.1, sigma=0.3, k=0.5, h=8.0, reset=False, head_start=4.0), {}]
    path = save_controller(
        tmp_path / "c.json",
        k,
        discrete_dt=1e-3,
        signals={"y": [("acc", "m/s^2"), "gyro", {"name": "disp", "unit": "m"}]},
        cusum=cusum,
        provenance={"gamma": 0.51, "plant": "test"},
    )
    f = load_controller(path)
    for name, value in k.matrices().items():
        assert_bit_equal(getattr(f.continuous, name), value)
    ad, bud, byd = discrete_controller(k, 1e-3)
    assert_bit_equal(f.discrete.a, ad)
    assert_bit_equal(f.discrete.b_u, bud)
    assert_bit_equal(f.discrete.b_y, byd)
    assert_bit_equal(f.discrete.c, k.c)
    assert (f.discrete.dt, f.discrete.method) == (1e-3, "zoh")
    assert f.signals.y == (Signal("acc", "m/s^2"), Signal("gyro"), Signal("disp", "m"))
    assert [s.name for s in f.signals.u] == ["u1", "u2"]
    assert [s.name for s in f.signals.r] == ["r1", "r2"]
    assert f.cusum == (cusum[0], CusumSettings())
    assert f.provenance["gamma"] == 0.51
    assert f.provenance["fdcontrol_version"] == fdcontrol.__version__
    assert f.provenance["created"].endswith("Z")
    assert f.dims == (4, 2, 3, 2)
    # Saving the loaded file writes the same text.
    again = save_controller(tmp_path / "again.json", f)
    assert again.read_text() == path.read_text()


def test_the_file_is_the_documented_json(tmp_path):
    k = random_controller(n=2, nu=1, ny=1, nr=1)
    path = save_controller(tmp_path / "c.json", k, discrete_dt=0.01, method="rk4")
    doc = json.loads(path.read_text())
    assert doc["format"] == "fdcontrol-controller" and doc["version"] == 1
    assert doc["continuous"]["a"]["shape"] == [2, 2]
    assert doc["continuous"]["a"]["data"] == k.a.ravel().tolist()  # row-major
    ad, bd = _core.discretize(k.a, np.hstack([k.b_u, k.b_y]), 0.01, "rk4")
    assert doc["discrete"]["a"]["data"] == ad.ravel().tolist()
    assert doc["discrete"]["b_y"]["data"] == bd[:, 1:].ravel().tolist()
    assert doc["discrete"]["method"] == "rk4"
    assert doc["cusum"] is None
    assert set(doc) == {
        "format",
        "version",
        "continuous",
        "discrete",
        "signals",
        "cusum",
        "provenance",
    }


def test_the_rk4_discretisation_is_one_runge_kutta_step():
    rng = np.random.default_rng(3)
    a, b, h = rng.normal(size=(3, 3)), rng.normal(size=(3, 2)), 0.05
    x, w = rng.normal(size=3), rng.normal(size=2)

    def f(s):
        return a @ s + b @ w

    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    step = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    ad, bd = _core.discretize(a, b, h, "rk4")
    np.testing.assert_allclose(ad @ x + bd @ w, step, rtol=1e-13, atol=1e-14)


@pytest.fixture
def good_doc(tmp_path):
    k = random_controller(n=2, nu=1, ny=2, nr=1)
    path = save_controller(tmp_path / "c.json", k, discrete_dt=0.01, cusum=[CusumSettings()])
    return json.loads(path.read_text())


def expect_error(doc_or_text, *parts):
    text = doc_or_text if isinstance(doc_or_text, str) else json.dumps(doc_or_text)
    with pytest.raises(ControllerFileError) as info:
        parse_controller(text, source="c.json")
    message = str(info.value)
    assert message.startswith("c.json: ")
    for part in parts:
        assert part in message, message
    return message


def test_bad_files_are_named_by_their_field(good_doc):
    # The messages are the Rust reader's, as fdcontrol-replay prints them.
    expect_error("{", "invalid JSON at line 1, column 1: EOF while parsing an object")
    nan = '{"format": "fdcontrol-controller", "version": 1, "a": NaN}'
    expect_error(nan, f"invalid JSON at line 1, column {nan.index('NaN') + 1}: expected value")
    text = json.dumps(good_doc)
    repeated = text.replace('"version": 1', '"version": 1, "version": 1')
    expect_error(repeated, "`.` at line 1, column 58: duplicate field `version`")
    repeated = text.replace('"provenance": {', '"provenance": {"x": [{"y": 1, "y": 2}], ')
    expect_error(repeated, "`provenance.x[0]` at line 1, column ", "duplicate key `y`")
    expect_error([1], "`.` at line 1, column 0: invalid type: sequence, expected a map")
    expect_error({**good_doc, "format": "other"}, '`format` is "other"')
    expect_error({**good_doc, "version": 3, "new": 1}, "unsupported format version 3")
    expect_error({**good_doc, "version": True}, "unsupported format version true")
    expect_error(
        {**good_doc, "colour": 1},
        "`colour` at line 1, column ",
        "unknown field `colour`, expected one of `format`, `version`, `continuous`",
    )
    del good_doc["provenance"]
    parse_controller(json.dumps(good_doc))
    doc = json.loads(json.dumps(good_doc))
    doc["continuous"]["b_y"]["data"] = doc["continuous"]["b_y"]["data"][:-1]
    expect_error(doc, "`continuous.b_y.data`: has 3 entries, expected rows x cols = 2 x 2")
    doc = json.loads(json.dumps(good_doc))
    doc["continuous"]["c"]["data"][0] = "1"
    expect_error(
        doc, "`continuous.c.data[0]` at line 1, column ", 'invalid type: string "1", expected f64'
    )
    doc = json.loads(json.dumps(good_doc))
    doc["discrete"]["c_r"] = {"shape": [1, 3], "data": [1.0, 2.0, 3.0]}
    expect_error(doc, "`discrete.c_r`: `c_r` has shape 1x3, expected 1x2")
    doc = json.loads(json.dumps(good_doc))
    doc["discrete"]["dt"] = 0
    expect_error(doc, "`discrete.dt`: `dt` = 0 is invalid")
    doc = json.loads(json.dumps(good_doc))
    doc["discrete"]["method"] = "tustin"
    expect_error(
        doc,
        "`discrete.method` at line 1, column ",
        "unknown variant `tustin`, expected one of `zoh`, `rk4`, `discrete-design`",
    )
    doc = json.loads(json.dumps(good_doc))
    doc["signals"]["y"] = doc["signals"]["y"][:1]
    expect_error(doc, "`signals.y`: has 1 entries, expected ny = 2")
    doc = json.loads(json.dumps(good_doc))
    doc["signals"]["r"][0]["name"] = "y1"
    expect_error(doc, '`signals.r[0].name`: "y1" is used twice')
    doc = json.loads(json.dumps(good_doc))
    doc["signals"]["u"][0]["name"] = "a,b"
    expect_error(doc, '`signals.u[0].name`: "a,b" contains a comma')
    doc = json.loads(json.dumps(good_doc))
    doc["cusum"][0]["sigma"] = 0.0
    expect_error(doc, "`cusum[0].sigma`: ", "= 0 is invalid", "> 0")
    doc = json.loads(json.dumps(good_doc))
    doc["cusum"][0]["head_start"] = 99.0
    expect_error(doc, "`cusum[0].head_start`: ", "= 99 is invalid", "0 <= head_start < h")
    doc = json.loads(json.dumps(good_doc))
    doc["cusum"][0]["reset"] = 1
    expect_error(
        doc, "`cusum[0].reset` at line 1, column ", "invalid type: integer `1`, expected a boolean"
    )
    doc = json.loads(json.dumps(good_doc))
    del doc["cusum"][0]["k"]
    expect_error(doc, "`cusum[0]` at line 1, column ", "missing field `k`")
    doc = json.loads(json.dumps(good_doc))
    doc["cusum"].append(doc["cusum"][0])
    expect_error(doc, "`cusum`: has 2 entries, expected one per residual (nr = 1)")
    doc = json.loads(json.dumps(good_doc))
    del doc["continuous"], doc["discrete"]
    expect_error(doc, "`.`: the file has neither a `continuous` nor a `discrete` form")


def test_a_repeated_format_key_is_read_by_its_last_value():
    # The header is checked first, as a JSON object whose last repeated key wins; a valid file
    # with a repeated key is refused by the strict reader after it (see above).
    expect_error('{"format": "x", "format": "y"}', '`format` is "y", expected')


def test_a_discrete_form_whose_step_matrix_overflows_is_refused(tmp_path):
    # New with the Rust reader: the discrete runtime's fused step matrix
    # [[a + b_u c, b_y + b_u d], [c, d], [c_r + d_ru c, d_ry + d_ru d]] must be finite.
    k = random_controller()
    c = k.c.copy()
    c[0, 0] = np.finfo(float).max
    k = k.replace(c=c)
    path = tmp_path / "c.json"
    with pytest.raises(
        ControllerFileError, match="`discrete`: `the fused step matrix` has a non-finite entry"
    ):
        save_controller(path, k, discrete_dt=1e-3)
    assert not path.exists()
    # The continuous form alone is valid and round-trips the largest double.
    doc = json.loads(save_controller(path, k).read_text())
    assert load_controller(path).continuous.c[0, 0] == np.finfo(float).max
    ad, bd = _core.discretize(k.a, np.hstack([k.b_u, k.b_y]), 1e-3, "zoh")
    discrete = {**k.matrices(), "a": ad, "b_u": bd[:, : k.nu], "b_y": bd[:, k.nu :]}
    doc["discrete"] = {
        "dt": 1e-3,
        "method": "zoh",
        **{
            name: {"shape": list(m.shape), "data": m.ravel().tolist()}
            for name, m in discrete.items()
        },
    }
    expect_error(doc, "`discrete`: `the fused step matrix` has a non-finite entry")


def test_a_file_that_is_not_utf8_names_the_byte_offset(tmp_path):
    path = tmp_path / "c.json"
    path.write_bytes(b'{"format": "fdcontrol-\xff"}')
    with pytest.raises(ControllerFileError) as info:
        load_controller(path)
    assert str(info.value) == f"{path}: not UTF-8 text (invalid byte at offset 22)"
    with pytest.raises(OSError):
        load_controller(tmp_path / "missing.json")


def test_a_discrete_only_file_loads(good_doc):
    del good_doc["continuous"]
    f = parse_controller(json.dumps(good_doc))
    assert f.continuous is None and f.discrete.dt == 0.01
    assert f.dims == (2, 1, 2, 1)


def test_save_rejects_what_a_reader_would(tmp_path):
    k = random_controller(n=2, nu=1, ny=2, nr=1)
    with pytest.raises(ControllerFileError, match=r"signals\.y"):
        save_controller(tmp_path / "c.json", k, signals={"y": ["only_one"]})
    with pytest.raises(ControllerFileError, match="cusum"):
        save_controller(tmp_path / "c.json", k, cusum=[CusumSettings(), CusumSettings()])
    with pytest.raises(ControllerFileError, match=r"discrete\.dt"):
        save_controller(tmp_path / "c.json", k, discrete_dt=-1.0)
    with pytest.raises(ControllerFileError, match=r"discrete\.method"):
        save_controller(tmp_path / "c.json", k, discrete_dt=0.1, method="euler")
    with pytest.raises(ControllerFileError, match="ObserverController"):
        save_controller(tmp_path / "c.json", k.matrices())
    f = load_controller(save_controller(tmp_path / "c.json", k))
    with pytest.raises(ControllerFileError, match="as it is"):
        save_controller(tmp_path / "d.json", f, discrete_dt=0.1)
    assert isinstance(f, ControllerFile)
    assert not (tmp_path / "d.json").exists()
