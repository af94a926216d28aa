"""The array types of attjax's signatures (jaxtyping), and the loop's row layout.

What a caller passes is an array of the named shape, or nested lists of numbers (converted by
the eager validation, which also checks their shapes). ``*#batch`` broadcasts: an ensemble's
fields need only broadcast against one another, numpy's way. What attjax returns is a JAX
array of its shape. The test suite checks every annotated call at run time (jaxtyping's import
hook with beartype), so a shape mistake there fails loudly; attjax itself checks nothing at
run time beyond its own validation, and costs nothing extra.

Inside the compiled loop a state's fields are not arrays of ``(*batch, size)`` but tuples of
one ``(n,)`` array per component (``Rows``, see ``_state.to_rows``): the layout that makes XLA's
CPU loops fast. A field annotated ``Rows`` is that layout, never a user's input.
"""

import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Int, Real, Shaped

_Nested = list | tuple  # nested lists of numbers, converted by the validation

Scalar = Real[ArrayLike, ""]
"""One number: a Python number, or an array of shape ``()``."""
BatchScalar = Real[ArrayLike, "*#batch"] | _Nested
"""One number per body: ``(*batch,)``, e.g. a moment of inertia or an Andoyer variable."""
Vector3 = Real[ArrayLike, "*#batch 3"] | _Nested
"""A 3-vector per body: rates ``omega = (p, q, r)``, a momentum, ZXZ angles, a torque."""
Quaternion = Real[ArrayLike, "*#batch 4"] | _Nested
"""A scalar-last quaternion ``(q1, q2, q3, q4)`` per body."""
Matrix3 = Real[ArrayLike, "*#batch 3 3"] | _Nested
"""A 3x3 matrix per body: an attitude matrix ``A`` (inertial to body) or an inertia tensor."""
Times = Real[ArrayLike, "*times"] | _Nested
"""Times in s, of any shape (``exact``) or increasing ``(n_t,)`` (``SaveAt(times=...)``)."""
SampleTimes = Real[ArrayLike, " n_t"] | _Nested
"""Increasing sample times in s, ``(n_t,)``: telemetry at any spacing, gaps included."""
Samples3 = Real[ArrayLike, "*#bodies n_t 3"] | _Nested
"""A history of 3-vectors: ``n_t`` samples per body (telemetry: gyro rates)."""
Samples4 = Real[ArrayLike, "*#bodies n_t 4"] | _Nested
"""A history of quaternions: ``n_t`` samples per body (telemetry: star-tracker attitudes)."""

# What attjax returns: its own axes (``*out``: the broadcast batch, and time axes where there are
# times), named apart from the inputs' so that they need not repeat them.
FloatArray = Float[Array, "..."]
"""A JAX float array of any shape."""
Vector3Out = Float[Array, "*out 3"]
"""3-vectors returned: rates, momenta, ZXZ angles."""
QuaternionOut = Float[Array, "*out 4"]
"""Scalar-last quaternions returned."""
Matrix3Out = Float[Array, "*out 3 3"]
"""Attitude matrices returned."""
BatchScalarOut = Float[Array, "*out"]
"""One number per body (and time) returned: an energy, a norm, a margin."""
SampleIndex = Int[Array, "*bodies"]
"""A sample index per body, ``-1`` for none (``Status``)."""

# A fit's results (NumPy), per history: ``*fits`` is the batch of histories, none for one.
PerFit = Shaped[np.ndarray, "*fits"] | np.generic
"""One number (or flag) per history: a NumPy array, or a NumPy number for one history."""
FitVectors = Float[np.ndarray, "*fits _"]
"""``k`` numbers per history (``ratios`` ``k = 2``, rates ``3``, quaternions ``4``)."""
FitMatrices = Float[np.ndarray, "*fits _ _"]
"""A ``k x k`` matrix per history (covariances, tensors)."""
FitFlags = Bool[np.ndarray, "*fits _"]
"""``k`` flags per history."""
SampleFlags = Bool[np.ndarray, "*fits n_t"]
"""A flag per sample of each history (``outliers``)."""

Rows = tuple[Shaped[Array, "*n"], ...]
"""The loop's layout of one field: one array per component, bodies along its axes (``(n,)`` in the
loop, ``()`` for one body); any dtype, as the loop's carry packs pairs of components into complex
numbers (``_compile.carry_layout``)."""
Component = Shaped[ArrayLike, "*n"]
"""One component of a field, or a field without components (an Andoyer variable)."""
Field = Shaped[ArrayLike, "..."]
"""A field as stored, its components (if any) on the last axis, before it is split into ``Rows``."""
