"""The joints' control law, as on a torque-controlled robot: a feed-forward torque and a PD servo.

    τ = clip(τ_ff + K_p (q_des − q) − K_d q̇, −τ_max, τ_max)

per joint, τ_max the URDF's effort. The gains are derived per joint, each from one reason:
- K_p = τ_max / servo_error: the servo alone would spend the joint's whole effort on an
  error of servo_error rad. The feed-forward carries the statics, so the servo only
  corrects: a soft servo (0.5 rad, bridge.engine.config) lets the planned torque, not a
  sub-millimetre position error at a contact, set the support force;
- K_d = 2 ζ √(K_p I): damping ratio ζ on the joint's own inertia I (the diagonal of
  the mass matrix at the start), so each joint settles without ringing.
At 0.5 rad the stiffest joint (the paper's wrist roll, 28 N·m/rad on 0.0024 kg·m²) has
ω dt = 0.11 at the 1 ms step; `gains` refuses any above MAX_OMEGA_DT.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bridge.errors import BridgeError

#: ω dt above this is refused: the explicit PD would ring or diverge at the engine's step
MAX_OMEGA_DT = 1.0


@dataclass(frozen=True)
class Gains:
    """Per joint, in the planner's order: K_p (N·m/rad), K_d (N·m·s/rad), and the effort limit τ_max (N·m)."""

    kp: np.ndarray
    kd: np.ndarray
    effort: np.ndarray

    def torque(self, q_des: np.ndarray, tau_ff: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """τ, clamped to the efforts (module docstring)."""
        return np.clip(tau_ff + self.kp * (q_des - q) - self.kd * qd, -self.effort, self.effort)


def gains(effort: np.ndarray, inertia: np.ndarray, servo_error: float, damping_ratio: float, dt: float) -> Gains:
    """The gains of each joint (module docstring); BridgeError when one would be unstable at dt."""
    if not servo_error > 0 or not damping_ratio > 0:
        raise BridgeError(f"servo_error ({servo_error}) and damping_ratio ({damping_ratio}) must be > 0")
    kp = np.asarray(effort, float) / servo_error
    inertia = np.asarray(inertia, float)
    kd = 2.0 * damping_ratio * np.sqrt(kp * inertia)
    omega_dt = np.sqrt(kp / inertia) * dt
    if np.any(omega_dt > MAX_OMEGA_DT):
        j = int(np.argmax(omega_dt))
        raise BridgeError(
            f"joint {j}: ω dt = {omega_dt[j]:.2f} at K_p {kp[j]:.0f} N·m/rad on {inertia[j]:.4f} kg·m²; "
            f"raise servo_error above {servo_error} rad"
        )
    return Gains(kp=kp, kd=kd, effort=np.asarray(effort, float))
