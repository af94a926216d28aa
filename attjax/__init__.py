"""attjax: batched, differentiable spacecraft attitude propagation in JAX.

Bodies: ``Inertia`` (principal moments) or ``InertiaTensor`` (products of inertia too),
with ``principal_axes``; torques (``GravityGradient`` on a ``CircularOrbit`` or a
``KeplerOrbit``, ``ConstantTorque``, or functions of your own) and a rotor momentum (a gyrostat), gathered
in a ``Dynamics``; ``vector_field`` gives the right-hand side to diffrax.

Sweeps: ``sweep`` runs Monte Carlo ensembles over ``Iy/Ix`` (and ``Iz/Ix``) and initial
conditions with on-the-fly summaries, chunked by memory, sharded over devices, resumable.

Representations: ``QuaternionState``, ``EulerState`` (ZXZ) and ``AndoyerState``, all
propagated by ``propagate`` and converted into one another by ``to_quaternion``,
``to_euler`` and ``to_andoyer``.

Conventions: scalar-last quaternions ``(q1, q2, q3, q4)``; the attitude matrix ``A``
maps inertial to body components; Euler angles are ZXZ ``(phi, theta, psi)`` with
``A = R3(psi) R1(theta) R3(phi)``. float64 needs ``jax.config.update("jax_enable_x64", True)``;
attjax never changes that setting itself. ``enable_compile_cache()`` keeps compiled and traced
programs on disk, so that a new process's first call loads them instead of compiling them.
"""

from . import elliptic as elliptic
from ._version import __version__ as __version__
from .analytic._closed_form import axisymmetric_andoyer as axisymmetric_andoyer
from .analytic._closed_form import axisymmetric_euler as axisymmetric_euler
from .analytic._closed_form import axisymmetric_omega as axisymmetric_omega
from .analytic._closed_form import axisymmetric_quaternion as axisymmetric_quaternion
from .analytic._exact import exact as exact
from .base._compile_cache import default_cache_dir as default_cache_dir
from .base._compile_cache import enable_compile_cache as enable_compile_cache
from .base._progress import ProgressBar as ProgressBar
from .base._pytree import pytree_dataclass as pytree_dataclass
from .base._spline import CubicSpline as CubicSpline
from .dynamics._andoyer import AndoyerState as AndoyerState
from .dynamics._andoyer import andoyer_hamiltonian as andoyer_hamiltonian
from .dynamics._andoyer import andoyer_rhs as andoyer_rhs
from .dynamics._euler_angles import MAX_STEP_ANGLE as MAX_STEP_ANGLE
from .dynamics._euler_angles import SINGULAR_AMPLIFICATION as SINGULAR_AMPLIFICATION
from .dynamics._euler_angles import EulerSingularityWarning as EulerSingularityWarning
from .dynamics._euler_angles import EulerState as EulerState
from .dynamics._euler_angles import euler_rhs as euler_rhs
from .dynamics._facets import AerodynamicTorque as AerodynamicTorque
from .dynamics._facets import Facets as Facets
from .dynamics._inertia import Inertia as Inertia
from .dynamics._inertia import euler_equations as euler_equations
from .dynamics._invariants import angular_momentum_body as angular_momentum_body
from .dynamics._invariants import angular_momentum_inertial as angular_momentum_inertial
from .dynamics._invariants import kinetic_energy as kinetic_energy
from .dynamics._invariants import quaternion_norm as quaternion_norm
from .dynamics._invariants import separatrix_margin as separatrix_margin
from .dynamics._magnetic import EddyCurrentDamping as EddyCurrentDamping
from .dynamics._magnetic import MagneticDipole as MagneticDipole
from .dynamics._magnetic import conducting_sphere as conducting_sphere
from .dynamics._quaternion import QuaternionState as QuaternionState
from .dynamics._quaternion import quaternion_rhs as quaternion_rhs
from .dynamics._rhs import vector_field as vector_field
from .dynamics._rotations import attitude_error as attitude_error
from .dynamics._rotations import matrix_to_quaternion as matrix_to_quaternion
from .dynamics._rotations import matrix_to_zxz as matrix_to_zxz
from .dynamics._rotations import quaternion_multiply as quaternion_multiply
from .dynamics._rotations import quaternion_to_matrix as quaternion_to_matrix
from .dynamics._rotations import quaternion_to_zxz as quaternion_to_zxz
from .dynamics._rotations import zxz_to_matrix as zxz_to_matrix
from .dynamics._rotations import zxz_to_quaternion as zxz_to_quaternion
from .dynamics._state import attitude_matrix as attitude_matrix
from .dynamics._state import body_rates as body_rates
from .dynamics._state import to_andoyer as to_andoyer
from .dynamics._state import to_euler as to_euler
from .dynamics._state import to_quaternion as to_quaternion
from .dynamics._tensor import InertiaTensor as InertiaTensor
from .dynamics._tensor import principal_axes as principal_axes
from .dynamics._torques import AbstractTorque as AbstractTorque
from .dynamics._torques import ConstantTorque as ConstantTorque
from .dynamics._torques import GravityGradient as GravityGradient
from .dynamics._torques import TorqueHistory as TorqueHistory
from .dynamics._torques import TorqueSum as TorqueSum
from .dynamics._torques import jacobi_integral as jacobi_integral
from .dynamics._vector_field import Dynamics as Dynamics
from .environment._atmosphere import ExponentialAtmosphere as ExponentialAtmosphere
from .environment._atmosphere import SampledAtmosphere as SampledAtmosphere
from .environment._frames import EARTH_ROTATION_RATE as EARTH_ROTATION_RATE
from .environment._frames import EarthRotation as EarthRotation
from .environment._frames import gmst as gmst
from .environment._frames import teme_to_inertial as teme_to_inertial
from .environment._geomagnetic import IGRF as IGRF
from .environment._geomagnetic import DipoleField as DipoleField
from .environment._orbits import EARTH_J2 as EARTH_J2
from .environment._orbits import EARTH_MU as EARTH_MU
from .environment._orbits import EARTH_RADIUS as EARTH_RADIUS
from .environment._orbits import CircularOrbit as CircularOrbit
from .environment._orbits import EphemerisOrbit as EphemerisOrbit
from .environment._orbits import KeplerOrbit as KeplerOrbit
from .environment._orbits import eccentric_anomaly as eccentric_anomaly
from .environment._time import Epoch as Epoch
from .identification._fit import default_model as default_model
from .identification._fit import fit as fit
from .identification._fit import fit_inertia as fit_inertia
from .identification._fit_result import InertiaFit as InertiaFit
from .identification._history import History as History
from .identification._models import Adam as Adam
from .identification._models import Huber as Huber
from .identification._models import LevenbergMarquardt as LevenbergMarquardt
from .identification._models import PrincipalModel as PrincipalModel
from .identification._models import TensorModel as TensorModel
from .identification._problem import LeastSquaresProblem as LeastSquaresProblem
from .identification._problem import least_squares_problem as least_squares_problem
from .io._aem import AemSegment as AemSegment
from .io._aem import AttitudeEphemeris as AttitudeEphemeris
from .io._aem import read_aem as read_aem
from .io._aem import write_aem as write_aem
from .io._csv import HistoryFileError as HistoryFileError
from .io._csv import read_history as read_history
from .solvers._integrate import propagate as propagate
from .solvers._observers import AbstractObserver as AbstractObserver
from .solvers._solution import SaveAt as SaveAt
from .solvers._solution import Solution as Solution
from .solvers._solvers import RK4 as RK4
from .solvers._solvers import AbstractSolver as AbstractSolver
from .solvers._solvers import rk4_step as rk4_step
from .solvers._splitting import Splitting as Splitting
from .solvers._status import RK4_MAX_STEP_ANGLE as RK4_MAX_STEP_ANGLE
from .solvers._status import NonFiniteWarning as NonFiniteWarning
from .solvers._status import Status as Status
from .solvers._status import StepSizeWarning as StepSizeWarning
from .solvers._terms import FreeRigidBody as FreeRigidBody
from .solvers._terms import Kick as Kick
from .solvers._terms import VectorField as VectorField
from .sweeps._summaries import SUMMARY_FIELDS as SUMMARY_FIELDS
from .sweeps._sweep import SweepResult as SweepResult
from .sweeps._sweep import chunk_size_for_memory as chunk_size_for_memory
from .sweeps._sweep import random_initial_conditions as random_initial_conditions
from .sweeps._sweep import rate_ratio_grid as rate_ratio_grid
from .sweeps._sweep import sweep as sweep

__all__ = [
    "AerodynamicTorque",
    "Facets",
    "ExponentialAtmosphere",
    "SampledAtmosphere",
    "EARTH_ROTATION_RATE",
    "conducting_sphere",
    "EddyCurrentDamping",
    "MagneticDipole",
    "DipoleField",
    "IGRF",
    "EphemerisOrbit",
    "Epoch",
    "eccentric_anomaly",
    "KeplerOrbit",
    "EARTH_J2",
    "teme_to_inertial",
    "gmst",
    "EarthRotation",
    "AbstractObserver",
    "AbstractSolver",
    "AbstractTorque",
    "Adam",
    "AemSegment",
    "AndoyerState",
    "AttitudeEphemeris",
    "CircularOrbit",
    "ConstantTorque",
    "CubicSpline",
    "Dynamics",
    "EARTH_MU",
    "EARTH_RADIUS",
    "EulerSingularityWarning",
    "EulerState",
    "FreeRigidBody",
    "GravityGradient",
    "History",
    "HistoryFileError",
    "Huber",
    "Inertia",
    "InertiaFit",
    "InertiaTensor",
    "Kick",
    "LeastSquaresProblem",
    "LevenbergMarquardt",
    "MAX_STEP_ANGLE",
    "NonFiniteWarning",
    "PrincipalModel",
    "ProgressBar",
    "QuaternionState",
    "RK4",
    "RK4_MAX_STEP_ANGLE",
    "SINGULAR_AMPLIFICATION",
    "SUMMARY_FIELDS",
    "SaveAt",
    "Solution",
    "Splitting",
    "Status",
    "StepSizeWarning",
    "SweepResult",
    "TensorModel",
    "TorqueHistory",
    "TorqueSum",
    "VectorField",
    "andoyer_hamiltonian",
    "andoyer_rhs",
    "angular_momentum_body",
    "angular_momentum_inertial",
    "attitude_error",
    "attitude_matrix",
    "axisymmetric_andoyer",
    "axisymmetric_euler",
    "axisymmetric_omega",
    "axisymmetric_quaternion",
    "body_rates",
    "chunk_size_for_memory",
    "default_cache_dir",
    "default_model",
    "elliptic",
    "enable_compile_cache",
    "euler_equations",
    "euler_rhs",
    "exact",
    "fit",
    "fit_inertia",
    "jacobi_integral",
    "least_squares_problem",
    "kinetic_energy",
    "matrix_to_quaternion",
    "matrix_to_zxz",
    "principal_axes",
    "propagate",
    "pytree_dataclass",
    "quaternion_multiply",
    "quaternion_norm",
    "quaternion_rhs",
    "quaternion_to_matrix",
    "quaternion_to_zxz",
    "random_initial_conditions",
    "rate_ratio_grid",
    "read_aem",
    "read_history",
    "rk4_step",
    "separatrix_margin",
    "sweep",
    "to_andoyer",
    "to_euler",
    "to_quaternion",
    "vector_field",
    "write_aem",
    "zxz_to_matrix",
    "zxz_to_quaternion",
]
