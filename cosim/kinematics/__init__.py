"""Pure kinematics of the Adept Quattro and of its hidden robot (numpy only, no I/O).

Everything a caller needs is re-exported here::

    from cosim.kinematics import DEFAULT_GEOMETRY, inverse_kinematics, leg_directions
"""
from cosim.kinematics.accuracy import max_position_error, worst_direction_gain
from cosim.kinematics.geometry import (ALL_LEG_SETS, DEFAULT_GEOMETRY, N_LEGS, Geometry, format_legs,
                                       leg_index, parse_legs)
from cosim.kinematics.hidden import (DEFAULT_TOL_M, HiddenSolutions, circle_centres, distance_to_circle,
                                     hidden_angles, hidden_forward_kinematics, mode_indicator)
from cosim.kinematics.jacobians import (error_matrices, first_order, interaction_matrices, skew, stack,
                                        stacked_interaction_matrix)
from cosim.kinematics.quattro import (arm_vectors, check_position, forward_kinematics, inverse_kinematics,
                                      leg_directions, leg_points, lowest_reach_z, reach_margin, reachable)
from cosim.kinematics.singularity import measures, sigma_min, type1_measure, type2_measure

__all__ = [name for name in dir() if not name.startswith("_")]
