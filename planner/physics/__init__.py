"""The statics of the paper: supports, the ZMP, the torques, and the check of a configuration.

- `statics`: Eqs. 1-4, the wrenches on the robot and the ZMP (numpy or casadi alike);
- `contact`, `rim`: the support candidates, a port's two edges (the paper) or its round rim;
- `torque`: Eqs. 7-11, the null-space torque on numpy;
- `controller`: `Controller`, the torque streamed for (q, γ): the plan's equilibrium, or the paper's Eq. 10;
- `Balance`: the ZMP the supports that touch would give, one compiled function;
- `Checker`, `violations`: a solution evaluated again with Pinocchio, and what it breaks;
- `ArmChain`, `arm_chains`, `WallRule`, `wall_rules`: the arms and the wall, as both the NLP and the check see them.
"""

from planner.physics import contact, controller, rim, statics, torque
from planner.physics.arms import ArmChain, arm_chains, link_of
from planner.physics.balance import Balance
from planner.physics.check import COMPLEMENTARITY_TOL, TOL, Checker, ContactState, Evaluation, HandState, violations
from planner.physics.contact import ACTIVE_FORCE, CONTACT_TOLERANCE, Candidate, ContactGeometry, SupportCandidate
from planner.physics.controller import CONTROLLERS, Controller, Support
from planner.physics.rim import RimCandidate, RimGeometry
from planner.physics.wall import WallRule, wall_rules

__all__ = [
    "ACTIVE_FORCE",
    "CONTROLLERS",
    "COMPLEMENTARITY_TOL",
    "CONTACT_TOLERANCE",
    "TOL",
    "ArmChain",
    "Balance",
    "Candidate",
    "Checker",
    "ContactGeometry",
    "ContactState",
    "Controller",
    "Evaluation",
    "HandState",
    "RimCandidate",
    "RimGeometry",
    "Support",
    "SupportCandidate",
    "WallRule",
    "arm_chains",
    "contact",
    "controller",
    "link_of",
    "rim",
    "statics",
    "torque",
    "violations",
    "wall_rules",
]
