"""Control laws on the generated dynamics (numpy only): one interface for every law.

``tau = ctrl.step(state, desired, wrench=None)`` with the small records of :mod:`.records`
(:class:`JointState`, :class:`JointReference`); the law's own state (estimates, filters) lives
in the object. Modules:

* :mod:`.records`: the per-sample records; :mod:`.gains`: gain checking and application;
  :mod:`.unknowns`: which parameters adapt; :mod:`.base`: the interface, the model protocol,
  the adaptive base class;
* :mod:`.joint`: PD (1.2), PD + gravity (1.8), computed torque (1.9)-(1.13);
* :mod:`.adaptive`: Craig (1.15)-(1.30), Slotine-Li (1.32)-(1.36), modified Slotine-Li
  (2.108)-(2.115), quasi-computed torque (2.116)-(2.119); :mod:`.composite`: composite
  adaptation (Slotine & Li 1989) on the acceleration-free filtered regressor;
* :mod:`.task`: the tool frame's task space (x = L(q), J, Jdot on selected rows);
* :mod:`.target`: target impedance (3.3), TIRT (3.8), the SPR pair of Appendix B;
* :mod:`.impedance`: Hogan's law (3.5)/(3.6), adaptive Algorithms 3.1 and 3.2;
* :mod:`.fused`, :mod:`.fused_impedance`: every law but plain PD on its generated C step
  (``fused=True``).
"""

from . import impedance
from .adaptive import Craig, ModifiedSlotineLi, QuasiComputedTorque, SlotineLi
from .base import Adaptive, Controller, DynamicsModel
from .composite import CompositeSlotineLi
from .gains import critically_damped, gain_matrix, physical_bounds
from .impedance import *  # noqa: F403 (its __all__, re-exported below)
from .joint import PD, ComputedTorque, PDGravity
from .records import JointReference, JointState, TaskReference
from .task import SingularJacobianError, TaskSpace
from .unknowns import Unknowns

__all__ = [
    "JointState",
    "JointReference",
    "TaskReference",
    "DynamicsModel",
    "Unknowns",
    "gain_matrix",
    "critically_damped",
    "physical_bounds",
    "Controller",
    "Adaptive",
    "PD",
    "PDGravity",
    "ComputedTorque",
    "Craig",
    "SlotineLi",
    "ModifiedSlotineLi",
    "QuasiComputedTorque",
    "CompositeSlotineLi",
    "TaskSpace",
    "SingularJacobianError",
    *impedance.__all__,
]
