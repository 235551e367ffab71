"""The control law's Python twin (pure numpy); the FMU is its C implementation."""
from cosim.control.law import (SIGMA_THRESHOLD, STATUS_DAMPED, STATUS_INVALID, STATUS_OK, UNIT_TOL,
                               ControlOutput, control_law)

__all__ = ["SIGMA_THRESHOLD", "STATUS_DAMPED", "STATUS_INVALID", "STATUS_OK", "UNIT_TOL",
           "ControlOutput", "control_law"]
