"""attjax: batched, differentiable spacecraft attitude propagation in JAX.

Bodies: ``Inertia`` (principal moments) or ``InertiaTensor`` (products of inertia too),
with ``principal_axes``; torques (``GravityGradient`` on a ``CircularOrbit``,
``ConstantTorque``, or functions of your own) and a rotor momentum (a gyrostat), gathered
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
from ._aem import AemSegment as AemSegment
from ._aem import AttitudeEphemeris as AttitudeEphemeris
from ._aem import read_aem as read_aem
from ._aem import write_aem as write_aem
from ._andoyer import AndoyerState as AndoyerState
from ._andoyer import andoyer_hamiltonian as andoyer_hamiltonian
from ._andoyer import andoyer_rhs as andoyer_rhs
from ._closed_form import axisymmetric_andoyer as axisymmetric_andoyer
from ._closed_form import axisymmetric_euler as axisymmetric_euler
from ._closed_form import axisymmetric_omega as axisymmetric_omega
from ._closed_form import axisymmetric_quaternion as axisymmetric_quaternion
from ._compile_cache import default_cache_dir as default_cache_dir
from ._compile_cache import enable_compile_cache as enable_compile_cache
from ._euler_angles import MAX_STEP_ANGLE as MAX_STEP_ANGLE
from ._euler_angles import SINGULAR_AMPLIFICATION as SINGULAR_AMPLIFICATION
from ._euler_angles import EulerSingularityWarning as EulerSingularityWarning
from ._euler_angles import EulerState as EulerState
from ._euler_angles import euler_rhs as euler_rhs
from ._exact import exact as exact
from ._identify import InertiaFit as InertiaFit
from ._identify import fit_inertia as fit_inertia
from ._inertia import Inertia as Inertia
from ._inertia import euler_equations as euler_equations
from ._integrate import propagate as propagate
from ._invariants import angular_momentum_body as angular_momentum_body
from ._invariants import angular_momentum_inertial as angular_momentum_inertial
from ._invariants import kinetic_energy as kinetic_energy
from ._invariants import quaternion_norm as quaternion_norm
from ._invariants import separatrix_margin as separatrix_margin
from ._observers import SUMMARY_FIELDS as SUMMARY_FIELDS
from ._observers import AbstractObserver as AbstractObserver
from ._progress import ProgressBar as ProgressBar
from ._pytree import pytree_dataclass as pytree_dataclass
from ._quaternion import QuaternionState as QuaternionState
from ._quaternion import quaternion_rhs as quaternion_rhs
from ._rhs import vector_field as vector_field
from ._rotations import attitude_error as attitude_error
from ._rotations import matrix_to_quaternion as matrix_to_quaternion
from ._rotations import matrix_to_zxz as matrix_to_zxz
from ._rotations import quaternion_multiply as quaternion_multiply
from ._rotations import quaternion_to_matrix as quaternion_to_matrix
from ._rotations import quaternion_to_zxz as quaternion_to_zxz
from ._rotations import zxz_to_matrix as zxz_to_matrix
from ._rotations import zxz_to_quaternion as zxz_to_quaternion
from ._solution import SaveAt as SaveAt
from ._solution import Solution as Solution
from ._solvers import RK4 as RK4
from ._solvers import AbstractSolver as AbstractSolver
from ._solvers import rk4_step as rk4_step
from ._spline import CubicSpline as CubicSpline
from ._splitting import Splitting as Splitting
from ._state import attitude_matrix as attitude_matrix
from ._state import body_rates as body_rates
from ._state import to_andoyer as to_andoyer
from ._state import to_euler as to_euler
from ._state import to_quaternion as to_quaternion
from ._status import RK4_MAX_STEP_ANGLE as RK4_MAX_STEP_ANGLE
from ._status import NonFiniteWarning as NonFiniteWarning
from ._status import Status as Status
from ._status import StepSizeWarning as StepSizeWarning
from ._sweep import SweepResult as SweepResult
from ._sweep import chunk_size_for_memory as chunk_size_for_memory
from ._sweep import random_initial_conditions as random_initial_conditions
from ._sweep import rate_ratio_grid as rate_ratio_grid
from ._sweep import sweep as sweep
from ._tensor import InertiaTensor as InertiaTensor
from ._tensor import principal_axes as principal_axes
from ._terms import FreeRigidBody as FreeRigidBody
from ._terms import Kick as Kick
from ._terms import VectorField as VectorField
from ._torques import EARTH_MU as EARTH_MU
from ._torques import EARTH_RADIUS as EARTH_RADIUS
from ._torques import AbstractTorque as AbstractTorque
from ._torques import CircularOrbit as CircularOrbit
from ._torques import ConstantTorque as ConstantTorque
from ._torques import GravityGradient as GravityGradient
from ._torques import TorqueHistory as TorqueHistory
from ._torques import TorqueSum as TorqueSum
from ._torques import jacobi_integral as jacobi_integral
from ._vector_field import Dynamics as Dynamics

__version__ = "0.1.0"

__all__ = [
    "AemSegment",
    "AttitudeEphemeris",
    "AbstractObserver",
    "AbstractSolver",
    "AbstractTorque",
    "AndoyerState",
    "CircularOrbit",
    "ConstantTorque",
    "CubicSpline",
    "Dynamics",
    "FreeRigidBody",
    "Kick",
    "EARTH_MU",
    "EARTH_RADIUS",
    "EulerSingularityWarning",
    "EulerState",
    "GravityGradient",
    "Inertia",
    "InertiaFit",
    "InertiaTensor",
    "MAX_STEP_ANGLE",
    "NonFiniteWarning",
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
    "TorqueHistory",
    "TorqueSum",
    "VectorField",
    "andoyer_hamiltonian",
    "elliptic",
    "enable_compile_cache",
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
    "euler_equations",
    "euler_rhs",
    "exact",
    "fit_inertia",
    "jacobi_integral",
    "kinetic_energy",
    "pytree_dataclass",
    "matrix_to_quaternion",
    "matrix_to_zxz",
    "principal_axes",
    "propagate",
    "quaternion_multiply",
    "quaternion_norm",
    "quaternion_rhs",
    "quaternion_to_matrix",
    "quaternion_to_zxz",
    "random_initial_conditions",
    "rate_ratio_grid",
    "read_aem",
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
