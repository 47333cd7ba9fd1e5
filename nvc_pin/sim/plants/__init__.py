"""Plants: the simulated robot that a closed loop drives, ``x[k+1] = plant.step(x[k], u[k])``.

* :class:`Plant` (:mod:`.base`): the interface (``ts``, ``step``, ``reset``, ``describe``) and the
  parameter changes every plant takes (``scale_mass`` by link, ``damping`` by joint).
* :class:`ModelPlant` (:mod:`.model`): Pinocchio's model, RK4 or semi-implicit Euler substeps.
* :class:`MujocoPlant` (:mod:`.mujoco`): MuJoCo on the same URDF (``pip install "nvc_pin[mujoco]"``;
  ``mujoco`` is imported when one is made).
* :class:`MujocoBipedPlant` (:mod:`.mujoco_biped`): the three-link biped on MuJoCo with soft point
  feet on a ground plane, handing back states in the hybrid model's stance labelling.
* :class:`HybridPlant` (:mod:`.hybrid`): a hybrid (legged) system's discretization, impacts
  inside each step; with :class:`MujocoBipedPlant` a :class:`ContactPlant` (touchdowns, stance
  force) and a :class:`ForcedPlant` (pushes).
* :func:`make_plant` (:mod:`.factory`): a plant by kind (``"model"``, ``"rk4"``, ``"mujoco"``);
  :class:`PlantSpec`: the plant, the measurement noise and the actuation delay as plain data.
"""

from .base import ContactPlant, ForcedPlant, Plant
from .factory import PLANT_KINDS, PlantSpec, make_plant, parse_damping, parse_mass_scale
from .hybrid import HybridPlant
from .model import ModelPlant
from .mujoco import MujocoPlant
from .mujoco_biped import FootContact, MujocoBipedPlant

__all__ = ["PLANT_KINDS", "ContactPlant", "FootContact", "ForcedPlant", "HybridPlant", "ModelPlant", "MujocoBipedPlant", "MujocoPlant", "Plant", "PlantSpec",
           "make_plant", "parse_damping", "parse_mass_scale"]
