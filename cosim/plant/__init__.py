"""The MuJoCo plant: the Adept Quattro with physical parallelograms.

    from cosim.plant import QuattroPlant, PlantParams, SERVO_TIME_CONSTANT_S

* :mod:`cosim.plant.params`: PlantParams, every physical and numerical parameter.
* :mod:`cosim.plant.model`: the MjSpec builder (geometry from cosim.kinematics).
* :mod:`cosim.plant.drive`: the motor drives and their consistent reference.
* :mod:`cosim.plant.participant`: QuattroPlant, the co-simulation participant.
"""
from cosim.plant.drive import SERVO_TIME_CONSTANT_S, ReferenceGenerator, static_torques
from cosim.plant.model import build_spec
from cosim.plant.params import PlantParams
from cosim.plant.participant import DEFAULT_START, INPUTS, OUTPUTS, QuattroPlant

__all__ = ["DEFAULT_START", "INPUTS", "OUTPUTS", "PlantParams", "QuattroPlant", "ReferenceGenerator",
           "SERVO_TIME_CONSTANT_S", "build_spec", "static_torques"]
