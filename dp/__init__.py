"""DP control application: observers, reference filter, PID, allocation (pure numpy).

Never imports taichi_ice or icetank. See the submodules for the equations and conventions.
"""

from .allocation import (
    AllocationResult,
    NullspaceAllocator,
    PseudoInverseAllocator,
    make_allocator,
    thrust_configuration_matrix,
)
from .application import ControlApplication, ControlOutput
from .controller import NonlinearPID, pid_bandwidth_hz, pid_closed_loop_poles
from .drift import DriftState, EllipticDrift, LinearDrift, NoDrift, make_drift
from .frames import DOF, R_bn, R_nb, wrap_angle
from .observers import KalmanObserver, ObserverCost, PassiveObserver
from .openwater import simulate_openwater, summarize
from .params import (
    AllocationParams,
    DriftParams,
    KalmanObserverParams,
    ObserverCostParams,
    PassiveObserverParams,
    PIDParams,
    ReferenceFilterParams,
    SensorParams,
    ThrusterParams,
    VesselModel,
)
from .plant import ControlPlantModel
from .reference import ReferenceFilter, ReferenceOutput
from .sensors import Sensors
from .thrusters import ThrusterDynamics

__all__ = [
    "AllocationParams",
    "AllocationResult",
    "ControlApplication",
    "ControlOutput",
    "ControlPlantModel",
    "DOF",
    "DriftParams",
    "DriftState",
    "EllipticDrift",
    "KalmanObserver",
    "KalmanObserverParams",
    "LinearDrift",
    "NoDrift",
    "NonlinearPID",
    "NullspaceAllocator",
    "ObserverCost",
    "ObserverCostParams",
    "PIDParams",
    "PassiveObserver",
    "PassiveObserverParams",
    "PseudoInverseAllocator",
    "R_bn",
    "R_nb",
    "ReferenceFilter",
    "ReferenceFilterParams",
    "ReferenceOutput",
    "SensorParams",
    "Sensors",
    "ThrusterDynamics",
    "ThrusterParams",
    "VesselModel",
    "make_allocator",
    "make_drift",
    "pid_bandwidth_hz",
    "pid_closed_loop_poles",
    "simulate_openwater",
    "summarize",
    "thrust_configuration_matrix",
    "wrap_angle",
]
