"""What both fits (principal and tensor) judge alike: the least noise a fit claims, when its
residuals suggest a local minimum, and the message of a fit that does not explain its data."""

import numpy as np

MODEL_FLOOR = (
    1e-9  # the models' own accuracy: the least noise, relative to the rates' rms (rad for attitudes)
)
UNEXPLAINED = 2.0  # a fit explains its data when its residuals' rms is within this many noises


def rate_floor(data_rms):
    """The least rate noise a fit claims, per body: the models' accuracy on rates of rms ``data_rms``
    (noise-free data would otherwise claim none)."""
    return MODEL_FLOOR * np.asarray(data_rms)


def local_minimum_margin(n_t):
    """How far (as a fraction) a residual rms over ``3 n_t`` residuals lies above the noise the
    data show by themselves before the fit is suspected of a local minimum: 4 standard
    deviations of that rms."""
    return 4 / np.sqrt(3 * n_t)


def explains(rms, noise):
    """Whether residuals of rms ``rms`` explain data of noise ``noise`` (``UNEXPLAINED``)."""
    return np.asarray(rms) <= UNEXPLAINED * np.asarray(noise)


def unexplained_message(rms, noise, unit, *, group="", after):
    """The verdict of a fit whose residuals' rms ``rms`` exceeds ``UNEXPLAINED`` noises ``noise``
    (in ``unit``; ``group`` "attitude " for attitudes), with what it suggests (``after``)."""
    return (
        f"the fit does not explain the data: {group}residual rms {rms:.3g} {unit} against a noise of "
        f"{noise:.3g} {unit} ({after})"
    )
