"""Prioritized fusion (Sec. 4 / Azad et al.): arm configurations that agree with a hand.

With theta1, theta2 and theta7..theta9 fixed at 0 the TCP lies on the
forearm's axis, so a hand position fixes the elbow flexion theta6 (law of
cosines) and leaves one free parameter, the swivel of the elbow about the
shoulder-hand axis.  :func:`arm_from_hand` solves theta3..theta6 in closed
form for given hand positions and swivel angles, vectorized over particles.

Swivel convention here: 0 = elbow on the side of the shoulder-hand axis
that points down (-z), positive turns the elbow outwards-then-up about the
axis shoulder -> hand (right-handed, right arm; mirrored for the left).
"""

from __future__ import annotations

import numpy as np

from bimimic.tracking.body.model import MIRROR, BodyModel


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def arm_from_hand(
    body: BodyModel,
    arm: str,
    hand: np.ndarray,
    swivel: np.ndarray,
    tcp_distance: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """theta3..theta6 (N,4) placing the TCP at ``hand`` (N,3, body frame) with the swivel (N,).

    ``tcp_distance`` (wrist -> point on the forearm's axis) places another
    point of the hand there instead, e.g. the skin blob's centre.  Returns
    the angles and ``reachable`` (N,): False where the hand is out of reach
    (then the arm is stretched toward it) or an angle leaves its limits.
    """
    hand = np.atleast_2d(np.asarray(hand, np.float64))
    swivel = np.broadcast_to(np.asarray(swivel, np.float64), (len(hand),))
    if arm == "left":
        hand = hand @ MIRROR  # the left arm is the right one mirrored in the x-z plane
    # right-arm chain with theta1 = theta2 = 0
    S = body.offsets["right"][0] + body.offsets["right"][2]
    Lu = -body.offsets["right"][5][2]
    Lf = -body.offsets["right"][7][2]
    Lt = body.tcp_distance if tcp_distance is None else float(tcp_distance)
    Lft = Lf + Lt  # elbow -> TCP, straight along the forearm
    d_vec = hand - S
    d = np.linalg.norm(d_vec, axis=1)
    reach_ok = (d <= Lu + Lft - 1e-9) & (d >= abs(Lu - Lft) + 1e-9)
    d = np.clip(d, abs(Lu - Lft) + 1e-6, Lu + Lft - 1e-6)
    n = _unit(d_vec)
    cos_a = (Lu**2 + d**2 - Lft**2) / (2 * Lu * d)  # angle at the shoulder
    sin_a = np.sqrt(np.clip(1 - cos_a**2, 0, 1))
    down = np.array([0.0, 0.0, -1.0])
    u = down - (n @ down)[:, None] * n
    # hand straight below/above the shoulder: fall back to the forward direction
    degenerate = np.linalg.norm(u, axis=1) < 1e-6
    u[degenerate] = (
        np.array([1.0, 0.0, 0.0]) - (n[degenerate] @ np.array([1.0, 0, 0]))[:, None] * n[degenerate]
    )
    u = _unit(u)
    v = np.cross(n, u)
    c, s = np.cos(swivel), np.sin(swivel)
    elbow = S + Lu * (cos_a[:, None] * n + sin_a[:, None] * (c[:, None] * u + s[:, None] * v))
    cos6 = (d**2 - Lu**2 - Lft**2) / (2 * Lu * Lft)
    theta6 = np.arccos(np.clip(cos6, -1, 1))
    z_u = _unit(S - elbow)  # the upper arm hangs along -z of its frame
    f = _unit(hand - elbow)
    # forearm = sin(theta6) x_u - cos(theta6) z_u  (elbow axis -y, see model.RIGHT_AXES)
    x_raw = f + np.cos(theta6)[:, None] * z_u
    straight = np.linalg.norm(x_raw, axis=1) < 1e-6
    x_raw[straight] = np.cross(z_u[straight], v[straight])
    x_u = _unit(x_raw - np.einsum("ij,ij->i", x_raw, z_u)[:, None] * z_u)
    y_u = np.cross(z_u, x_u)
    R = np.stack([x_u, y_u, z_u], axis=2)  # columns: the upper arm's axes in the body frame
    # R = Ry(-theta3) Rx(-theta4) Rz(theta5)  (right axes -y, -x, +z)
    beta = np.arcsin(np.clip(-R[:, 1, 2], -1, 1))
    alpha = np.arctan2(R[:, 0, 2], R[:, 2, 2])
    gamma = np.arctan2(R[:, 1, 0], R[:, 1, 1])
    q = np.column_stack([-alpha, -beta, gamma, theta6])
    lim = body.arm_limits("right")[2:6]
    in_limits = ((q >= lim[:, 0] - 1e-9) & (q <= lim[:, 1] + 1e-9)).all(axis=1)
    return q, reach_ok & in_limits


def reference_swivel(
    body: BodyModel, arm: str, hand: np.ndarray, elbow: np.ndarray | None, n: int = 36
) -> float:
    """The swivel whose elbow is nearest ``elbow`` (3,), or the lowest valid elbow when None."""
    from bimimic.tracking.body.fk import forward_kinematics_arm

    sw = np.linspace(-np.pi, np.pi, n, endpoint=False)
    q4, ok = arm_from_hand(body, arm, np.repeat(np.asarray(hand)[None], n, axis=0), sw)
    q9 = np.zeros((n, 9))
    q9[:, 2:6] = q4
    e = forward_kinematics_arm(body, arm, q9).points[f"{arm}_elbow"]
    score = e[:, 2] if elbow is None else np.linalg.norm(e - elbow, axis=1)
    score = np.where(ok, score, np.inf)
    if not np.isfinite(score).any():
        score = e[:, 2] if elbow is None else np.linalg.norm(e - elbow, axis=1)
    return float(sw[int(np.argmin(score))])
