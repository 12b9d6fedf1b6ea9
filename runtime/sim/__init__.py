"""Simulation: plants, trajectories, the digital-control loop (numpy, Pinocchio).

* :mod:`.plant`: the plant protocol and :class:`PinocchioPlant` (one arm, true parameters,
  friction, an external wrench at the tool frame);
* :mod:`.trajectory`: desired trajectories (``t -> JointReference``);
* :mod:`.loop`: :func:`simulate`, one arm under a sampled controller;
* :mod:`.realistic`: :class:`RealisticPlant`, encoders, amplifier lag, unmodelled friction,
  torque noise (each off by default);
* :mod:`.contact`: a stiff wall and a wrist force sensor (chapter 3);
* :mod:`.mujoco_plant`: MuJoCo as a second plant built from the same spec (import it directly);
* :mod:`.multi`: several arms holding one object;
* :mod:`.result`: :class:`SimResult`, the run's arrays.
"""

from . import multi
from .contact import ForceSensor, Wall, WallEnvironment
from .loop import Environment, PayloadChange, SensorNoise, simulate
from .multi import *  # noqa: F403 (its __all__, re-exported below)
from .plant import PinocchioPlant, Plant, Wrench
from .realistic import Imperfections, RealisticPlant
from .result import SimResult
from .trajectory import Constant, Sinusoids, Trajectory

__all__ = [
    "Plant",
    "PinocchioPlant",
    "RealisticPlant",
    "Imperfections",
    "Wall",
    "WallEnvironment",
    "ForceSensor",
    "Wrench",
    "Environment",
    "PayloadChange",
    "SensorNoise",
    "Trajectory",
    "Sinusoids",
    "Constant",
    "SimResult",
    "simulate",
    *multi.__all__,
]
