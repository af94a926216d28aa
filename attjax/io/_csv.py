"""Spin histories in CSV files: ``read_history``, what ``attjax fit`` reads."""

import csv
import pathlib

import numpy as np

from ..identification._history import History

RATE_COLUMNS = ("t", "p", "q", "r")
QUATERNION_COLUMNS = ("q1", "q2", "q3", "q4")
ROTOR_COLUMNS = ("h1", "h2", "h3")
TORQUE_COLUMNS = ("tau1", "tau2", "tau3")


class HistoryFileError(ValueError):
    """A malformed history file: a ``ValueError`` whose message names the file, the line or the
    column it is about.

    >>> import pathlib, tempfile, attjax as aj
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "bad.csv"
    >>> _ = path.write_text(chr(10).join(["t,p,q,r", "0,0.1,0.0,0.0", "1,0.1,oops,0.0"]))
    >>> try:
    ...     aj.read_history(path)
    ... except aj.HistoryFileError as error:
    ...     print("line 3" in str(error))
    True
    """


def read_history(path, *, sigma=None, sigma_attitude=None):
    """A spin ``History`` of one spacecraft from a CSV file, checked line by line.

    The file has a header and the columns ``t,p,q,r`` (s, rad/s) and/or ``q1,q2,q3,q4``
    (scalar-last attitude quaternions, inertial to body), and optionally ``h1,h2,h3`` (the
    wheels' momentum in body axes, N m s) and ``tau1,tau2,tau3`` (a known body torque, N m),
    sampled at the rows' times; blank lines are skipped.

    Arguments:
        path: the file.
        sigma, sigma_attitude: the noise of the rates (rad/s) and of the attitudes (rad), if known.

    Returns:
        A ``History``, its wheel momentum and torque (if given) sampled at its times.

    Raises:
        HistoryFileError (a ``ValueError``): naming the file, the line and the column of a
            missing or incomplete column group, a value that is not a finite number, a row
            too short, times that do not increase, a quaternion that is not unit, or fewer
            than 10 samples.

    >>> import pathlib, tempfile, numpy as np, attjax as aj
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "spin.csv"
    >>> rows = "\\n".join(f"{t},0.1,0.0,0.02" for t in range(12))
    >>> _ = path.write_text("t,p,q,r\\n" + rows + "\\n")
    >>> history = aj.read_history(path, sigma=1e-5)
    >>> history.n_samples, history.omega.shape, history.q is None
    (12, (12, 3), True)
    """
    path = pathlib.Path(path)
    try:
        handle = path.open(newline="")
    except OSError as error:
        raise HistoryFileError(f"{path}: cannot read ({error.strerror})") from None
    with handle:
        reader = csv.reader(handle)
        header = [h.strip() for h in next(reader, [])]
        required = RATE_COLUMNS if not set(QUATERNION_COLUMNS) <= set(header) else ("t",)
        missing = [c for c in required if c not in header]
        if missing:
            raise HistoryFileError(
                f"{path}: missing column(s) {', '.join(missing)} (header: {','.join(header) or 'empty'})"
            )
        optional = {}
        groups = {
            "rate": RATE_COLUMNS[1:],
            "quaternion": QUATERNION_COLUMNS,
            "rotor momentum": ROTOR_COLUMNS,
            "torque": TORQUE_COLUMNS,
        }
        for name, group in groups.items():
            present = [c for c in group if c in header]
            if present and len(present) < len(group):
                absent = [c for c in group if c not in header]
                raise HistoryFileError(f"{path}: {name} columns are incomplete: missing {', '.join(absent)}")
            optional[name] = bool(present)
        columns = ("t",) + sum((groups[name] for name in groups if optional[name]), ())
        index = [header.index(c) for c in columns]
        rows = []
        for line, row in enumerate(reader, start=2):
            if not row or all(not cell.strip() for cell in row):
                continue
            if len(row) < len(header):
                raise HistoryFileError(f"{path}, line {line}: {len(row)} values for {len(header)} columns")
            values = []
            for name, i in zip(columns, index, strict=True):
                try:
                    value = float(row[i])
                except ValueError:
                    raise HistoryFileError(
                        f"{path}, line {line}, column {name}: not a number: {row[i]!r}"
                    ) from None
                if not np.isfinite(value):
                    raise HistoryFileError(f"{path}, line {line}, column {name}: not finite: {row[i]!r}")
                values.append(value)
            rows.append((line, values))
    if len(rows) < 10:
        raise HistoryFileError(f"{path}: {len(rows)} samples; a fit needs at least 10")
    lines = np.array([line for line, _ in rows])
    data = np.array([values for _, values in rows])
    t = data[:, 0]
    back = np.flatnonzero(~(np.diff(t) > 0))
    if back.size:
        i = back[0] + 1
        raise HistoryFileError(
            f"{path}, line {lines[i]}: t = {t[i]:g} does not increase (previous {t[i - 1]:g})"
        )
    parts, at = {}, 1
    for name in groups:
        parts[name] = data[:, at : at + len(groups[name])] if optional[name] else None
        at += len(groups[name]) if optional[name] else 0
    q = parts["quaternion"]
    if q is not None:
        norm = np.linalg.norm(q, axis=1)
        bad = np.abs(norm - 1) > 1e-6
        if bad.any():
            k = int(np.argmax(bad))
            raise HistoryFileError(f"{path}, line {lines[k]}: quaternion norm {norm[k]:.9g} is not 1")
    h, tau = parts["rotor momentum"], parts["torque"]
    return History(t, parts["rate"], q, None if h is None else (t, h), None if tau is None else (t, tau),
                   sigma, sigma_attitude)  # fmt: skip
