"""The planner library: the paper's math, on numpy, casadi and Pinocchio only.

No process, no Zenoh, no GUI: the bridge, the planner service, the app and the
records stand on it (the layers are a contract in pyproject.toml).
"""
