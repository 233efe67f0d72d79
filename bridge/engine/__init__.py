"""The MuJoCo backend: the robot, the bar and the glovebox in a physics engine that knows nothing of the planner's statics.

- `config`: its settings;
- `meshes`: the URDF made readable by MuJoCo (COLLADA to STL, in the cache);
- `world`: the engine's model, from the same URDF and scene file as the planner's;
- `servo`: the joints' control law and gains;
- `robot`: the Backend (bridge.backend) that steps it, in real time or in lock-step with the stream.
"""
