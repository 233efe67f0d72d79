"""The bridge: the only process that talks to the robot, and the safety it enforces by itself."""
