"""CCSDS AEM files: the standard's own example read, attitudes written by attjax read back,
the other conventions (version 1's scalar first, frames the other way) turned into attjax's,
and bad files refused naming the line."""

import datetime
import pathlib

import numpy as np
import pytest

import attjax as aj
from conftest import SEED_IX, SEED_IZ

EXAMPLE = pathlib.Path(__file__).parent / "data" / "aem_example_g4.txt"  # CCSDS 504.0-B-2, annex G-4
EPS = float(np.finfo(float).eps)


def test_the_standards_example_is_read_whole():
    aem = aj.read_aem(EXAMPLE)
    assert aem.header == {"CCSDS_AEM_VERS": "2.0", "CREATION_DATE": "2002-11-04T17:22:31",
                          "ORIGINATOR": "NASA/JPL", "MESSAGE_ID": "A7015Z3"}  # fmt: skip
    first, second = aem.segments
    assert first.metadata["OBJECT_NAME"] == "MARS GLOBAL SURVEYOR" and first.metadata["TIME_SYSTEM"] == "UTC"
    assert first.metadata["INTERPOLATION_DEGREE"] == "7" and len(first.metadata["COMMENT"]) == 3
    assert (
        second.metadata["OBJECT_NAME"] == "mars global surveyor"
        and "INTERPOLATION_METHOD" not in second.metadata
    )
    assert first.epoch == datetime.datetime(1996, 11, 28, 21, 29, 7, 255500)
    # 21:29:07.2555 to 22:08:03.5555 and 22:08:04.5555, then to 01:28:02.5555 two days on
    # (86,400 + 9,053 + 5,282 s);
    # the fractions are kept apart from the whole seconds, so the differences are exact
    expected = [0.0, 2336.3, 2337.3, 100735.3]
    np.testing.assert_allclose(first.t, expected, rtol=0, atol=1e-9)
    assert (
        second.epoch == datetime.datetime(1996, 12, 18, 12, 5, 0, 555500) and second.t[-1] == 897780.0
    )  # 10 days and 9 h 23 min
    raw = np.array([[0.56748, 0.03146, 0.45689, 0.68427], [0.42319, -0.45697, 0.23784, 0.74533],
                    [-0.84532, 0.26974, -0.06532, 0.45652],
                    [0.74563, -0.45375, 0.36875, 0.31964]])  # fmt: skip
    # the file's five digits leave |q| within 3.4e-6 of 1: normalised on reading
    np.testing.assert_allclose(np.linalg.norm(first.q, axis=1), 1.0, rtol=0, atol=2 * EPS)
    np.testing.assert_allclose(
        first.q, raw / np.linalg.norm(raw, axis=1, keepdims=True), rtol=0, atol=2 * EPS
    )
    np.testing.assert_allclose(first.q, raw, rtol=0, atol=5e-6)
    aj.QuaternionState(np.zeros((4, 3)), first.q)  # unit quaternions attjax takes


def test_attitudes_written_by_attjax_are_read_back(tmp_path):
    """The seed's body propagated exactly, written and read back: the same times (the epochs
    are written to the nanosecond) and quaternions (17 digits, then normalised: 1 ulp)."""
    t = np.linspace(0.0, 6000.0, 61) + 0.123456789
    inertia = aj.Inertia(SEED_IX, 0.9 * SEED_IX, SEED_IZ)
    states = aj.exact(
        aj.QuaternionState(np.array([0.0246, 0.01, 0.003]), np.array([0.0, 0, 0, 1])), inertia, t
    )
    q = np.asarray(states.q)
    path = tmp_path / "seed.aem"
    aj.write_aem(path, t, q, epoch="2024-03-01T12:00:00.5", object_name="SEED", object_id="2024-999Z",
                 comments=["the seed's test case"])  # fmt: skip
    aem = aj.read_aem(path)
    (segment,) = aem.segments
    assert aem.header["CCSDS_AEM_VERS"] == "2.0" and aem.header["ORIGINATOR"] == "attjax"
    assert segment.metadata["REF_FRAME_A"] == "EME2000" and segment.metadata["REF_FRAME_B"] == "SC_BODY_1"
    assert segment.metadata["COMMENT"] == ["the seed's test case"]
    assert segment.epoch == datetime.datetime(2024, 3, 1, 12, 0, 0, 623457)  # 0.5 + 0.123456789, to the µs
    np.testing.assert_allclose(segment.t, t - t[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(segment.q, q, rtol=0, atol=2 * EPS)
    assert "START_TIME = 2024-03-01T12:00:00.623456789" in path.read_text()


def test_version_1_conventions_become_attjaxs(tmp_path):
    """Scalar first (``QUATERNION_TYPE = FIRST``) and body to inertial (``ATTITUDE_DIR = B2A``,
    or frame A the body's) are turned into a scalar-last quaternion from inertial to body."""
    q = np.array([0.2, -0.4, 0.1, 0.8888194417315589])  # attjax's: scalar last, inertial to body
    conjugate = q * [-1, -1, -1, 1]
    cases = {
        "QUATERNION_TYPE = FIRST\nREF_FRAME_A = EME2000\nREF_FRAME_B = SC_BODY_1": np.roll(q, 1),
        "ATTITUDE_DIR = B2A\nREF_FRAME_A = EME2000\nREF_FRAME_B = SC_BODY_1": conjugate,
        "REF_FRAME_A = SC_BODY_1\nREF_FRAME_B = EME2000": conjugate,
    }
    for k, (keywords, written) in enumerate(cases.items()):
        path = tmp_path / f"{k}.aem"
        row = " ".join(repr(float(x)) for x in written)
        header = "CCSDS_AEM_VERS = 1.0\nCREATION_DATE = 2024-01-01T00:00:00\nORIGINATOR = X\n"
        meta = f"OBJECT_NAME = A\nOBJECT_ID = B\n{keywords}\nTIME_SYSTEM = TAI\nATTITUDE_TYPE = QUATERNION"
        data = f"2024-001T00:00:00 {row}\n2024-001T00:00:10 {row}"
        path.write_text(f"{header}\nMETA_START\n{meta}\nMETA_STOP\n\nDATA_START\n{data}\nDATA_STOP\n")
        (segment,) = aj.read_aem(path).segments
        np.testing.assert_allclose(segment.q, [q, q], rtol=0, atol=2 * EPS, err_msg=keywords)
        assert segment.t.tolist() == [0.0, 10.0] and segment.epoch == datetime.datetime(2024, 1, 1)


GOOD = EXAMPLE.read_text()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            ("ATTITUDE_TYPE   = QUATERNION", "ATTITUDE_TYPE   = EULER_ANGLE", 1),
            "line 26: ATTITUDE_TYPE 'EULER_ANGLE'",
        ),
        (("1996-11-28T22:08:04.5555", "1996-11-28T22:08:02.5555", 1), "line 28: the epochs must increase"),
        (
            ("0.42319  -0.45697 0.23784  0.74533", "0.42319  -0.45697 0.23784", 1),
            "line 27: a QUATERNION line",
        ),
        (("0.42319  -0.45697", "0.52319  -0.45697", 1), "line 27: |q| = 1.04"),
        (("1996-11-28T22:08:03.5555", "1996-11-28 22:08:03", 1), "line 27: expected an epoch and four"),
        (
            ("1996-11-28T22:08:03.5555", "1996-13-28T22:08:03", 1),
            "line 27: '1996-13-28T22:08:03' is not a valid epoch: month must be in 1..12",
        ),
        (("CCSDS_AEM_VERS = 2.0", "CCSDS_OEM_VERS = 2.0", 1), "is not an AEM"),
        (
            ("DATA_STOP\n\nMETA_START", "\nMETA_START", 1),
            "line 31: META_START before DATA_STOP",
        ),
    ],
)
def test_bad_files_are_refused_naming_the_line(tmp_path, change, message):
    path = tmp_path / "bad.aem"
    path.write_text(GOOD.replace(*change))
    with pytest.raises(ValueError) as error:
        aj.read_aem(path)
    assert message in str(error.value), str(error.value)


def test_bad_attitudes_are_refused_before_writing(tmp_path):
    path, q = tmp_path / "x.aem", np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
    kw = dict(epoch="2024-01-01T00:00:00", object_name="A", object_id="B")
    for t, quaternions, message in [
        (np.array([0.0, 2.0, 1.0]), q, r"t must increase, but t\[2\] = 1.0 follows t\[1\] = 2.0"),
        (np.arange(3.0), 1.01 * q, r"q must be a unit quaternion .*, got \|q\| = 1.01"),
        (np.arange(3.0), q[:2], r"t \(n,\) and q \(n, 4\)"),
        (np.array([0.0, np.nan, 2.0]), q, "finite"),
    ]:
        with pytest.raises(ValueError, match=message):
            aj.write_aem(path, t, quaternions, **kw)
    with pytest.raises(ValueError, match="not an AEM epoch"):
        aj.write_aem(path, np.arange(3.0), q, **{**kw, "epoch": "yesterday"})
    assert not path.exists()
