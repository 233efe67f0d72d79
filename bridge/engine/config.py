"""The MuJoCo backend's settings, apart from the engine so the CLI reads its defaults cheaply."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EngineConfig:
    """The MuJoCo backend's settings; these defaults are the product's (the CLI reads them here)."""

    #: rad: the servo alone spends a joint's whole effort on this error (bridge.engine.servo). Measured on
    #: the paper's path: at 0.05 the stiff servos turned the edges' sub-millimetre mismatch into 50-100 N,
    #: the forearms left the edges at waypoint 4 and the robot tipped (7°); at 0.2 it ended at 3.7°; at
    #: 0.5 and 1.0 it stayed upright (0.6°)
    servo_error: float = 0.5
    #: the servo's damping ratio on each joint's inertia: critical, no ringing
    damping_ratio: float = 1.0
    #: Coulomb friction of a port's ring or edge on a forearm. 0: the planner's assumption, as no measured
    #: value for a forearm on a glove port's ring is known here. Measured on the paper's path: from 0.05 on,
    #: friction takes from the lean's backward push at the far end and the bridge faults (tests/system)
    port_friction: float = 0.0
    #: lock-step: the engine advances with the stream, not the wall clock (tests)
    lockstep: bool = False
    #: s of engine time, lock-step only: the first hold settles the contacts this long, then the engine
    #: waits for the first command, so a stream starts from the same state however long the approval took
    #: (in real time it ran free until then: the lean benchmark's maxima moved by up to 18 mm between runs)
    settle_s: float = 1.0
    #: the ports, posts and wall in the engine's world (False: a test's world with nothing to lean on)
    supports: bool = True
    #: N, a push on the bar along +y (the path's forward), for push_s from push_at_s of each stream's time
    push: float = 0.0
    push_at_s: float = 1.0
    push_s: float = 0.2
    #: MuJoCo's passive viewer window (needs a display)
    viewer: bool = False
