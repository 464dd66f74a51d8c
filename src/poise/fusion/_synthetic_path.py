"""Motions of the synthetic trials (private): rests and smooth turns with straight moves.

A turn of angle A about a body axis u in T s follows the cycloid
``θ(t) = A (t/T − sin(2πt/T)/(2π))`` (rate and angular acceleration zero at both ends); a
concurrent move from p0 to p1 follows the same profile, so orientation, body rate, angular
acceleration and acceleration are closed forms at every sample.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from poise.rotation.axis_angle import quaternion_from_rotvec
from poise.rotation.euler import quaternion_from_euler
from poise.rotation.quaternion import quat_multiply, quat_normalize
from poise.sensors.motion import RigidBodyMotion
from poise.sensors.scenarios import concatenate_motions

Array = NDArray[np.float64]


class Path:
    """A motion built segment by segment: rests and turns with concurrent straight moves."""

    def __init__(self, rate_hz: float, q0: Array, p0: Array | None = None) -> None:
        self.rate_hz = rate_hz
        self.q = quat_normalize(np.asarray(q0, dtype=np.float64))
        self.p = np.zeros(3) if p0 is None else np.asarray(p0, dtype=np.float64)
        self.parts: list[RigidBodyMotion] = []
        self.pos: list[Array] = []
        self.segments: list[tuple[str, int, int]] = []
        self.n = 0

    @property
    def t(self) -> float:
        """Time at the end of the path so far, s."""
        return self.n / self.rate_hz

    def _add(self, kind: str, m: RigidBodyMotion, pos: Array) -> None:
        self.parts.append(m)
        self.pos.append(pos)
        self.segments.append((kind, self.n, self.n + len(m.t)))
        self.n += len(m.t)

    def rest(self, duration: float) -> None:
        """Hold still for ``duration`` s."""
        m = RigidBodyMotion.static(self.q, max(duration, 2 / self.rate_hz), self.rate_hz)
        self._add("rest", m, np.tile(self.p, (len(m.t), 1)))

    def turn(
        self,
        axis: Array,
        angle: float,
        duration: float,
        to: Array | None = None,
        kind: str = "move",
    ) -> None:
        """Turn ``angle`` rad about the body ``axis`` in ``duration`` s, moving to ``to`` (m)."""
        n = max(int(round(duration * self.rate_hz)), 2)
        dur = n / self.rate_hz
        tau = np.arange(n) / n
        s = 2 * np.pi * tau
        u = np.asarray(axis, dtype=np.float64)
        u = u / np.linalg.norm(u)
        th = angle * (tau - np.sin(s) / (2 * np.pi))
        dth = angle / dur * (1 - np.cos(s))
        ddth = angle / dur * (2 * np.pi / dur) * np.sin(s)
        q = quat_multiply(np.broadcast_to(self.q, (n, 4)), quaternion_from_rotvec(th[:, None] * u))
        dp = np.zeros(3) if to is None else np.asarray(to, dtype=np.float64) - self.p
        pos = self.p + (tau - np.sin(s) / (2 * np.pi))[:, None] * dp
        acc = (2 * np.pi * np.sin(s) / dur**2)[:, None] * dp
        m = RigidBodyMotion(
            np.arange(n) / self.rate_hz,
            quat_normalize(q),
            dth[:, None] * u,
            ddth[:, None] * u,
            acc,
        )
        self._add(kind, m, pos)
        self.q = quat_normalize(quat_multiply(self.q, quaternion_from_rotvec(angle * u)))
        self.p = self.p + dp

    def build(self) -> tuple[RigidBodyMotion, Array]:
        """The joined motion and the sensor positions (N, 3) in m."""
        return concatenate_motions(self.parts, self.rate_hz), np.vstack(self.pos)

    def mask(self, *kinds: str) -> NDArray[np.bool_]:
        """Samples of the segments of the given kinds."""
        out = np.zeros(self.n, dtype=bool)
        for k, a, b in self.segments:
            if k in kinds:
                out[a:b] = True
        return out


def unit(rng: np.random.Generator) -> Array:
    """A uniformly random unit vector."""
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def start_pose(rng: np.random.Generator) -> Array:
    """Random heading, roll and pitch within ±30°."""
    ypr = [rng.uniform(-np.pi, np.pi), *rng.uniform(-np.pi / 6, np.pi / 6, 2)]
    return quaternion_from_euler(np.array(ypr))


def rests(duration_s: float) -> tuple[float, float]:
    """Rest-length range: 5–10 s in a full trial (≥ 40 s), shorter in a short one."""
    return (5.0, 10.0) if duration_s >= 40 else (duration_s / 12, duration_s / 7)


def initial_rest(duration_s: float) -> float:
    """Initial rest (filters converge; not scored): 5 s, or 15 % of a short trial."""
    return min(5.0, 0.15 * duration_s)


def wander(
    path: Path,
    rng: np.random.Generator,
    until: float,
    *,
    angle_deg: tuple[float, float] = (45, 180),
    turn_s: tuple[float, float] = (1.0, 3.0),
    pause_s: tuple[float, float] = (0.0, 1.0),
    box: float = 0.0,
    centre: Array | None = None,
) -> None:
    """Turns about random body axes (and moves within a cube of side ``box`` m) until ``until``."""
    c = np.zeros(3) if centre is None else centre
    while path.t < until:
        to = c + rng.uniform(-box / 2, box / 2, 3) if box > 0 else None
        ang = np.deg2rad(rng.uniform(*angle_deg)) * rng.choice([-1, 1])
        path.turn(unit(rng), ang, rng.uniform(*turn_s), to)
        if pause_s[1] > 0 and path.t < until:
            path.rest(rng.uniform(*pause_s))
