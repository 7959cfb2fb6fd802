"""Single-rigid-body whole-body controller for the Bonnie biped.

Each control tick turns desired CoM and orientation motion into the two feet's 4-component
wrenches ``(f_x, f_y, f_z, tau_z)`` by solving the 8-variable QP of the user's note (the seed).
Runs on the robot: it imports numpy, scipy, qpsolvers and solver backends only, never mujoco,
gymnasium or torch.

Quick start::

    import numpy as np
    import wbc

    controller = wbc.SingleRigidBodyWBC(wbc.WBCConfig())
    state = wbc.RigidBodyState(
        p_com_world_m=[0, 0, 0.55], v_com_world_mps=[0, 0, 0], R_body_to_world=np.eye(3),
        omega_world_radps=[0, 0, 0], p_foot_world_m=[[0, -0.1, 0], [0, 0.1, 0]],
    )
    result = controller.solve(state, wbc.Reference(p_com_world_m=[0, 0, 0.55]), (True, True))
    result.wrench_right, result.wrench_left   # [f_x, f_y, f_z, tau_z] each, N and N m
"""

from wbc import so3
from wbc.config import WBCConfig
from wbc.constraints import constraint_bounds, constraint_matrix, friction_matrix
from wbc.controller import SingleRigidBodyWBC
from wbc.desired import desired_angular_acceleration, desired_com_acceleration
from wbc.dynamics import dynamics_matrix, dynamics_target
from wbc.exceptions import (
    InvalidInput,
    SensorFailure,
    SolverFailure,
    SolverNotAvailable,
    WBCError,
)
from wbc.fallback import static_support_wrench
from wbc.joint_torques import foot_wrench_to_joint_torques
from wbc.qp import qp_matrices, seed_cost
from wbc.result import WBCResult, WBCStatus
from wbc.solvers import available_solvers
from wbc.state import Reference, RigidBodyState

__version__ = "0.1.0"

__all__ = [
    "InvalidInput",
    "Reference",
    "RigidBodyState",
    "SensorFailure",
    "SingleRigidBodyWBC",
    "SolverFailure",
    "SolverNotAvailable",
    "WBCConfig",
    "WBCError",
    "WBCResult",
    "WBCStatus",
    "available_solvers",
    "constraint_bounds",
    "constraint_matrix",
    "desired_angular_acceleration",
    "desired_com_acceleration",
    "dynamics_matrix",
    "dynamics_target",
    "foot_wrench_to_joint_torques",
    "friction_matrix",
    "qp_matrices",
    "seed_cost",
    "so3",
    "static_support_wrench",
]
