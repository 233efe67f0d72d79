"""`glovebox planner`: the process that plans the supervisor's goals and streams the approved plan.

It stands on the planner library and the wire; the math is all in planner/.
"""
