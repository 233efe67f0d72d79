"""The robot: the URDF through Pinocchio, its kinematic chain in casadi, and its hold on the bar.

- `Robot`, `load_robot`: a URDF, or a reduction of one to the arms (planner.model.reduced);
- `Kinematics`: the same chain as casadi expressions, for the NLP;
- `Grasp`, `grasp_at`: how the two hands hold the bar.
"""

from planner.model.grasp import Grasp, grasp_at
from planner.model.kinematics import Kinematics, Placement
from planner.model.load import load_robot
from planner.model.robot import Robot, capsules, checked, joint_axis

__all__ = [
    "Grasp",
    "Kinematics",
    "Placement",
    "Robot",
    "capsules",
    "checked",
    "grasp_at",
    "joint_axis",
    "load_robot",
]
