"""CCSDS Attitude Ephemeris Messages (AEM, CCSDS 504.0-B-2, the KVN form): ``read_aem`` and
``write_aem``, so that attitude histories exchange with Orekit, GMAT and STK.

Quaternions only (``ATTITUDE_TYPE = QUATERNION``), in attjax's convention on both sides: scalar
last, rotating inertial to body components. A file whose frames run the other way (``REF_FRAME_A``
the body, or version 1's ``ATTITUDE_DIR = B2A``) or whose quaternions put the scalar first
(version 1's ``QUATERNION_TYPE = FIRST``) is turned into that convention on reading.

Times are kept in the file's own ``TIME_SYSTEM``, as written: ``t`` counts seconds from a
segment's first epoch with every day 86,400 s long, so that a UTC segment across a leap second
is one second short there (UTC is not converted to a uniform scale).
"""

import dataclasses
import datetime
import math
import pathlib
import re

import numpy as np

from ..base._checkpoint import atomic_write_text
from ..base._checks import check_finite, check_increasing
from ..dynamics._quaternion import check_unit_quaternions
from ..identification._history import History

VERSION = "2.0"
_EPOCH = re.compile(r"^(\d{4})-(?:(\d{2})-(\d{2})|(\d{3}))T(\d{2}):(\d{2}):(\d{2})(\.\d+)?Z?$")
_NORM_LIMIT = 1e-3  # farther from unit than a file's rounding: not a quaternion
_BODY_PREFIX = "SC_BODY"


@dataclasses.dataclass(frozen=True)
class AemSegment:
    """One segment of an AEM: its metadata, epochs and quaternions.

    Attributes:
        metadata: the segment's keywords and their values, as written (``OBJECT_NAME``,
            ``REF_FRAME_A``, ``TIME_SYSTEM``, ...), with its ``COMMENT`` lines under
            ``"COMMENT"`` (a list).
        epoch: the first epoch, a ``datetime.datetime`` in the file's time system (naive).
        t: ``(n,)`` seconds from ``epoch``.
        q: ``(n, 4)`` unit quaternions, scalar last, inertial (or frame A) to body.

    Its ``history(sigma_attitude=None)`` is the segment as a ``History`` for ``fit``.

    >>> import pathlib, tempfile, numpy as np, attjax as aj
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "sat.aem"
    >>> q = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, np.sin(0.05), np.cos(0.05)]])
    >>> names = dict(object_name="SAT", object_id="2024-001A")
    >>> aj.write_aem(path, [0.0, 10.0], q, epoch="2024-03-01T12:00:00", **names)
    >>> aem = aj.read_aem(path)
    >>> segment = aem.segments[0]
    >>> segment.epoch.isoformat(), segment.t.tolist(), segment.metadata["OBJECT_NAME"]
    ('2024-03-01T12:00:00', [0.0, 10.0], 'SAT')
    """

    metadata: dict
    epoch: datetime.datetime
    t: np.ndarray
    q: np.ndarray

    def history(self, sigma_attitude=None):
        """The segment's attitudes as a ``History`` (``t`` from its first epoch), for ``fit``.

        Arguments:
            sigma_attitude: the attitudes' noise, rad, if known.

        Returns:
            A ``History`` of attitudes alone (an AEM of quaternions carries no rates).
        """
        return History(self.t, q=self.q, sigma_attitude=sigma_attitude)


@dataclasses.dataclass(frozen=True)
class AttitudeEphemeris:
    """An attitude ephemeris message, as ``read_aem`` reads it.

    Attributes:
        header: its header's keywords (``CCSDS_AEM_VERS``, ``CREATION_DATE``, ``ORIGINATOR``, ...).
        segments: its ``AemSegment`` list, in the file's order.

    >>> import pathlib, tempfile, numpy as np, attjax as aj
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "sat.aem"
    >>> q = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, np.sin(0.05), np.cos(0.05)]])
    >>> names = dict(object_name="SAT", object_id="2024-001A")
    >>> aj.write_aem(path, [0.0, 10.0], q, epoch="2024-03-01T12:00:00", **names)
    >>> aem = aj.read_aem(path)
    >>> aem.header["CCSDS_AEM_VERS"], len(aem.segments)
    ('2.0', 1)
    """

    header: dict
    segments: list


def parse_epoch(text):
    """An AEM epoch (``YYYY-MM-DDThh:mm:ss[.s...]`` or day of year ``YYYY-DDDThh:mm:ss``) as
    ``(datetime at whole seconds, fraction of a second)``, or ``ValueError`` naming it.

    >>> parse_epoch("1996-11-28T21:29:07.2555")
    (datetime.datetime(1996, 11, 28, 21, 29, 7), 0.2555)
    >>> parse_epoch("2000-100T00:00:00")[0].date()
    datetime.date(2000, 4, 9)
    """
    match = _EPOCH.match(text.strip())
    if not match:
        raise ValueError(f"{text!r} is not an AEM epoch (YYYY-MM-DDThh:mm:ss or YYYY-DDDThh:mm:ss)")
    year, month, day, doy, hour, minute, second, fraction = match.groups()
    try:
        if doy is not None:
            if not 1 <= int(doy) <= 366:
                raise ValueError(f"day of year {doy} is not in 1..366")
            date = datetime.date(int(year), 1, 1) + datetime.timedelta(days=int(doy) - 1)
        else:
            date = datetime.date(int(year), int(month), int(day))
        whole = datetime.datetime(date.year, date.month, date.day, int(hour), int(minute), int(second))
    except ValueError as error:
        raise ValueError(f"{text!r} is not a valid epoch: {error}") from None
    return whole, float(fraction or 0.0)


def _seconds(epochs):
    """Seconds from the first of the parsed ``epochs`` (whole seconds and fractions apart, so
    that a fraction keeps all its digits)."""
    whole = np.array([(e - epochs[0][0]).total_seconds() for e, _ in epochs])
    return whole + (np.array([f for _, f in epochs]) - epochs[0][1])


def read_aem(path):
    """Read a CCSDS AEM (KVN) file.

    Arguments:
        path: the file.

    Returns:
        An ``AttitudeEphemeris``: its header and segments, each with its metadata, first epoch,
        times ``t`` from it (s) and unit quaternions ``q`` in attjax's convention.

    Raises:
        ValueError: naming the line, for a file that is not an AEM, an attitude type other
            than ``QUATERNION``, a data line without an epoch and four numbers, a quaternion
            farther than 1e-3 from unit, or epochs that do not increase.

    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "a.aem"
    >>> write_aem(path, np.array([0.0, 10.0]), np.array([[0, 0, 0, 1.0], [0, 0, 0.6, 0.8]]),
    ...           epoch="2024-03-01T12:00:00", object_name="SAT", object_id="2024-001A")
    >>> aem = read_aem(path)
    >>> aem.segments[0].t.tolist(), aem.segments[0].q[1].tolist()
    ([0.0, 10.0], [0.0, 0.0, 0.6, 0.8])
    """
    lines = pathlib.Path(path).read_text().splitlines()
    header, segments, k = {}, [], 0

    def where(i):
        return f"{path}, line {i + 1}"

    while k < len(lines) and lines[k].strip() != "META_START":
        key, value = _keyword(lines[k], where(k))
        if key is not None:
            header[key] = value
        k += 1
    if "CCSDS_AEM_VERS" not in header:
        raise ValueError(f"{path} is not an AEM: no CCSDS_AEM_VERS before the first META_START")
    while k < len(lines):
        if not lines[k].strip():
            k += 1
            continue
        if lines[k].strip() != "META_START":
            raise ValueError(f"{where(k)}: expected META_START, got {lines[k].strip()!r}")
        metadata, k = _block(lines, k + 1, "META_STOP", where)
        k = _skip_to(lines, k, "DATA_START", where)
        rows, k = _data(lines, k, where)
        segments.append(_segment(header, metadata, rows, where))
    if not segments:
        raise ValueError(f"{path} has no segment (META_START ... DATA_STOP)")
    return AttitudeEphemeris(header, segments)


def _keyword(line, where):
    """``(KEY, value)`` of a ``KEY = value`` line, ``("COMMENT", text)``, or ``(None, None)``."""
    text = line.strip()
    if not text:
        return None, None
    if text.startswith("COMMENT"):
        return "COMMENT", text[len("COMMENT") :].strip()
    if "=" not in text:
        raise ValueError(f"{where}: expected KEYWORD = value, got {text!r}")
    key, value = (part.strip() for part in text.split("=", 1))
    return key, value


def _block(lines, k, stop, where):
    """The keywords from line ``k`` to ``stop``: ``(metadata, line after stop)``."""
    metadata = {"COMMENT": []}
    while k < len(lines) and lines[k].strip() != stop:
        key, value = _keyword(lines[k], where(k))
        if key == "COMMENT":
            metadata["COMMENT"].append(value)
        elif key is not None:
            metadata[key] = value
        k += 1
    if k == len(lines):
        raise ValueError(f"{where(k - 1)}: the file ends before {stop}")
    return metadata, k + 1


def _skip_to(lines, k, word, where):
    while k < len(lines) and not lines[k].strip():
        k += 1
    if k == len(lines) or lines[k].strip() != word:
        raise ValueError(f"{where(min(k, len(lines) - 1))}: expected {word}")
    return k + 1


def _data(lines, k, where):
    """The data lines ``[(line index, epoch text, numbers)]`` up to DATA_STOP."""
    rows = []
    while k < len(lines) and lines[k].strip() != "DATA_STOP":
        text = lines[k].strip()
        if text in ("META_START", "META_STOP", "DATA_START"):
            raise ValueError(f"{where(k)}: {text} before DATA_STOP")
        if text and not text.startswith("COMMENT"):
            words = text.split()
            try:
                numbers = [float(w) for w in words[1:]]
            except ValueError:
                raise ValueError(f"{where(k)}: expected an epoch and four numbers, got {text!r}") from None
            rows.append((k, words[0], numbers))
        k += 1
    if k == len(lines):
        raise ValueError(f"{where(k - 1)}: the file ends before DATA_STOP")
    return rows, k + 1


def _segment(header, metadata, rows, where):
    kind = metadata.get("ATTITUDE_TYPE", "").upper()
    if kind != "QUATERNION":
        first = where(rows[0][0]) if rows else where(0)
        raise ValueError(f"{first}: ATTITUDE_TYPE {kind!r}; only QUATERNION segments are read")
    if not rows:
        raise ValueError(f"{where(0)}: a segment without data lines")
    epochs = []
    for k, epoch, numbers in rows:
        if len(numbers) != 4:
            raise ValueError(
                f"{where(k)}: a QUATERNION line holds an epoch and 4 numbers, got {len(numbers)}"
            )
        try:
            epochs.append(parse_epoch(epoch))
        except ValueError as error:
            raise ValueError(f"{where(k)}: {error}") from None
    q = np.array([numbers for _, _, numbers in rows])
    if metadata.get("QUATERNION_TYPE", "LAST").upper() == "FIRST":  # version 1
        q = np.roll(q, -1, axis=1)
    frame_a = metadata.get("REF_FRAME_A", "").upper()
    body_first = frame_a.startswith(_BODY_PREFIX)
    if metadata.get("ATTITUDE_DIR", "A2B").upper() == "B2A":  # version 1
        body_first = not body_first
    if body_first:  # body to inertial: its conjugate maps inertial to body
        q = q * np.array([-1.0, -1.0, -1.0, 1.0])
    norm = np.linalg.norm(q, axis=1)
    far = np.abs(norm - 1) > _NORM_LIMIT
    if far.any():
        k = rows[int(np.argmax(far))][0]
        raise ValueError(
            f"{where(k)}: |q| = {norm[far][0]:.6g} is not a unit quaternion (beyond {_NORM_LIMIT})"
        )
    t = _seconds(epochs)
    steps = np.diff(t)
    if (steps <= 0).any():
        k = rows[int(np.argmax(steps <= 0)) + 1][0]
        raise ValueError(f"{where(k)}: the epochs must increase, this one does not follow the one before")
    # the first epoch's fraction is kept in the datetime to the microsecond (t is exact)
    epoch = epochs[0][0] + datetime.timedelta(microseconds=round(epochs[0][1] * 1e6))
    return AemSegment(metadata, epoch, t, q / norm[:, None])


def format_epoch(epoch, seconds):
    """``epoch`` plus ``seconds`` as an AEM epoch, to the nanosecond.

    >>> format_epoch(datetime.datetime(2024, 3, 1, 12), 10.25)
    '2024-03-01T12:00:10.250000000'
    """
    whole = math.floor(seconds)
    nanoseconds = epoch.microsecond * 1000 + round((seconds - whole) * 1e9)
    at = epoch.replace(microsecond=0) + datetime.timedelta(seconds=whole + nanoseconds // 10**9)
    return f"{at:%Y-%m-%dT%H:%M:%S}.{nanoseconds % 10**9:09d}"


def write_aem(path, t, q, *, epoch, object_name, object_id, center_name="EARTH", ref_frame_a="EME2000",
              ref_frame_b="SC_BODY_1", time_system="UTC", originator="attjax", comments=()):  # fmt: skip
    """Write attitudes as a CCSDS AEM (KVN, version 2.0, one quaternion segment), atomically.

    Arguments:
        path: the file to write.
        t: ``(n,)`` increasing seconds from ``epoch``.
        q: ``(n, 4)`` unit quaternions, scalar last, inertial to body (attjax's ``q``).
        epoch: the instant ``t = 0``: an ISO string (``"2024-03-01T12:00:00"``) or a
            ``datetime.datetime``, in ``time_system``.
        object_name, object_id: the spacecraft's name and international designator.
        center_name, ref_frame_a, ref_frame_b, time_system: the AEM's metadata; frame A is
            the inertial frame and B the body's.
        originator: the header's ``ORIGINATOR``.
        comments: lines of ``COMMENT`` in the segment's metadata.

    Returns:
        None: the file is written atomically (a temporary file, then a rename).

    Raises:
        ValueError: for times that are not finite and increasing, quaternions that are not
            ``(n, 4)`` unit ones, or a bad epoch.

    The epochs are written to the nanosecond and the quaternions with 17 significant digits, so
    that ``read_aem`` gives back the same times (within 0.5 ns) and the same quaternions.

    >>> import pathlib, tempfile, numpy as np, attjax as aj
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "sat.aem"
    >>> q = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, np.sin(0.05), np.cos(0.05)]])
    >>> names = dict(object_name="SAT", object_id="2024-001A")
    >>> aj.write_aem(path, [0.0, 10.0], q, epoch="2024-03-01T12:00:00", **names)
    >>> bool((aj.read_aem(path).segments[0].q == q).all())
    True
    """
    t, q = np.asarray(t, float), np.asarray(q, float)
    if t.ndim != 1 or len(t) < 1 or q.shape != (len(t), 4):
        raise ValueError(f"write_aem takes t (n,) and q (n, 4), got shapes {t.shape} and {q.shape}")
    check_finite("write_aem's t", t)
    check_finite("write_aem's q", q)
    check_increasing("write_aem's t", "t", t)
    check_unit_quaternions("write_aem's q", q)
    if isinstance(epoch, str):
        whole, fraction = parse_epoch(epoch)
        t, epoch = t + fraction, whole
    if not isinstance(epoch, datetime.datetime):
        raise ValueError(f"epoch must be an ISO string or a datetime, got {epoch!r}")
    epoch = epoch.replace(tzinfo=None)
    epochs = [format_epoch(epoch, s) for s in t]
    now = datetime.datetime.now(datetime.UTC)
    lines = [f"CCSDS_AEM_VERS = {VERSION}", f"CREATION_DATE = {now:%Y-%m-%dT%H:%M:%S}",
             f"ORIGINATOR = {originator}", "", "META_START", *(f"COMMENT {c}" for c in comments),
             f"OBJECT_NAME = {object_name}", f"OBJECT_ID = {object_id}", f"CENTER_NAME = {center_name}",
             f"REF_FRAME_A = {ref_frame_a}", f"REF_FRAME_B = {ref_frame_b}", f"TIME_SYSTEM = {time_system}",
             f"START_TIME = {epochs[0]}", f"STOP_TIME = {epochs[-1]}", "ATTITUDE_TYPE = QUATERNION",
             "META_STOP", "", "DATA_START"]  # fmt: skip
    lines += [f"{e} " + " ".join(f"{x:.17g}" for x in row) for e, row in zip(epochs, q, strict=True)]
    lines += ["DATA_STOP", ""]
    atomic_write_text(pathlib.Path(path), "\n".join(lines))
