"""The supervisor's colours (RGB 0-255): one set, for the rules' verdicts and the drawing alike."""

GREEN = (30, 170, 60)  # feasible, the ZMP, the safe circle
RED = (220, 40, 40)  # infeasible, the FZMP
AMBER = (240, 170, 20)  # safe, but short of the target
GREY = (160, 160, 160)  # pending, an unloaded edge
ORANGE = (255, 140, 0)  # a loaded edge
FORCE = (230, 80, 20)  # the force arrows
BAR = (200, 120, 30)
GHOST_BAR = (120, 160, 255)
OUTLINE = (40, 40, 40)  # the support polygon
WALL = (90, 90, 90)
RIM = (60, 60, 60)
