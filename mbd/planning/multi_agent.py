"""Cooperative tracking of a moving target by N differential-drive robots (THEORY.md §16).

Every sample ``dt`` each robot ``i`` chooses a turn rate from a small set
``Omega_i = {-w_max, 0, +w_max}`` (``K_i = 3``: right, straight, left); its speed is not
a decision but computed toward the target:

* ``v_ig = v_g,est + d_ig / dt * 1 / (1 + exp(-a (d_ig - r0)))`` with ``v_g,est`` the
  target speed averaged over the last ``F`` samples and ``d_ig`` the distance to the
  predicted target ``g^ = 2 g(t_n) - g(t_n-1)``;
* ``v_i = xi_i v_ig``, ``xi_i = rho_i / max_j rho_j``, ``rho_i = d_ci / R0`` when the
  robot is further than ``R0`` from the team centre, else 1 (laggards speed up).

The predicted position after decision ``w`` (delay ``Td``, previous command
``(v', w')``) is ``x^ = x + v' Td cos(th + w' Td) + v (dt - Td) cos(th + w' Td +
w (dt - Td))`` (and ``sin`` for ``y``).  The cost of robot ``i`` for a joint decision
``d = (d_1 .. d_N)`` has four components:

* collision: ``I1 = k1 / min(d^_ij, d^_io, d^_ig)`` (nearest robot, obstacle, target);
* team spread: ``I2 = k2 |c^ - p^_i|_1`` (Manhattan distance to the predicted centre);
* tracking: ``I3 = k3 |c^ - g^|``;
* formation: ``I4 = k4 |p^_i - p*_i|``, where the reference formation (offsets from the
  target) is scaled and turned so that its slot of the leader (the robot nearest the
  target) lies on the leader.

Decision rules on the cost tensor ``I[i, d_1, .., d_N]``: pure Nash equilibria; the
Stackelberg equilibrium with the robot of the largest cost as leader (followers play a
Nash equilibrium among themselves, the leader assumes the one worst for it); min-max
(each robot minimises its worst case, always exists); among several Nash equilibria the
one that spreads the cost most evenly, ``min_S sum_i (I_i(S) - mean_j I_j(S))^2``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from mbd.errors import MbdError

__all__ = [
    "GameError",
    "TeamState",
    "TrackingGame",
    "decide",
    "minmax",
    "most_even",
    "nash_equilibria",
    "stackelberg",
    "track",
]


class GameError(MbdError, ValueError):
    """A game or team that cannot be evaluated as given."""


def _profiles(costs: np.ndarray) -> list[tuple[int, ...]]:
    return list(itertools.product(*(range(k) for k in costs.shape[1:])))


def nash_equilibria(
    costs: np.ndarray, players: tuple[int, ...] | None = None, fixed: dict | None = None
) -> list[tuple[int, ...]]:
    """Pure Nash equilibria of the game ``costs[i, d_1, .., d_N]`` (costs are minimised).

    ``players`` restricts the deviations checked to those players (the others' decisions
    are ``fixed``: ``{player: decision}``), as the followers' game of a Stackelberg leader.
    """
    costs = np.asarray(costs, dtype=float)
    n = costs.shape[0]
    if costs.ndim != n + 1:
        raise GameError(f"cost tensor of {n} players must have {n + 1} axes, got {costs.ndim}")
    players = tuple(range(n)) if players is None else players
    fixed = fixed or {}
    out = []
    for d in _profiles(costs):
        if any(d[p] != v for p, v in fixed.items()):
            continue
        stable = True
        for i in players:
            alt = list(d)
            own = costs[(i, *d)]
            for k in range(costs.shape[1 + i]):
                alt[i] = k
                if costs[(i, *alt)] < own - 1e-12:
                    stable = False
                    break
            if not stable:
                break
        if stable:
            out.append(d)
    return out


def most_even(costs: np.ndarray, equilibria: list[tuple[int, ...]]) -> tuple[int, ...]:
    """The equilibrium whose costs spread most evenly: ``min sum_i (I_i - mean I)^2``."""
    if not equilibria:
        raise GameError("no equilibria to choose from")
    costs = np.asarray(costs, dtype=float)

    def spread(d: tuple[int, ...]) -> float:
        c = costs[(slice(None), *d)]
        return float(np.sum((c - c.mean()) ** 2))

    return min(equilibria, key=spread)


def minmax(costs: np.ndarray) -> tuple[int, ...]:
    """Each robot's decision minimising its worst cost over all the others' decisions."""
    costs = np.asarray(costs, dtype=float)
    n = costs.shape[0]
    out = []
    for i in range(n):
        others = tuple(a for a in range(n) if a != i)
        worst = np.max(costs[i], axis=others) if others else costs[i]
        out.append(int(np.argmin(worst)))
    return tuple(out)


def stackelberg(
    costs: np.ndarray, leader: int | None = None, current: tuple[int, ...] | None = None
) -> tuple[int, ...] | None:
    """Stackelberg equilibrium with ``leader`` announcing first (``None`` if none exists).

    The default leader is the robot with the largest cost at the ``current`` decisions
    (default: the first decision of everyone).  For every leader decision the followers
    play a Nash equilibrium among themselves; the leader assumes the one worst for it and
    picks the decision whose worst case is best.
    """
    costs = np.asarray(costs, dtype=float)
    n = costs.shape[0]
    if leader is None:
        current = current or (0,) * n
        leader = int(np.argmax(costs[(slice(None), *current)]))
    followers = tuple(i for i in range(n) if i != leader)
    best, best_cost = None, np.inf
    for dl in range(costs.shape[1 + leader]):
        eq = nash_equilibria(costs, followers, {leader: dl})
        if not eq:
            continue
        worst = max(eq, key=lambda d: costs[(leader, *d)])
        if costs[(leader, *worst)] < best_cost - 1e-12:
            best, best_cost = worst, float(costs[(leader, *worst)])
    return best


def decide(
    costs: np.ndarray, rule: str = "nash", current: tuple[int, ...] | None = None
) -> tuple[int, ...]:
    """The arbiter: joint decision by ``rule`` ("nash", "stackelberg" or "minmax").

    Nash picks the most even of several equilibria; Nash and Stackelberg fall back to
    min-max when no equilibrium exists.
    """
    if rule == "nash":
        eq = nash_equilibria(costs)
        return most_even(costs, eq) if eq else minmax(costs)
    if rule == "stackelberg":
        return stackelberg(costs, current=current) or minmax(costs)
    if rule == "minmax":
        return minmax(costs)
    raise GameError(f"unknown decision rule {rule!r}; choose nash, stackelberg or minmax")


# ------------------------------------------------------------------ tracking game
@dataclass
class TeamState:
    """Positions (N, 2), headings, previous commands and the target's recent positions."""

    p: np.ndarray
    theta: np.ndarray
    v_prev: np.ndarray
    w_prev: np.ndarray
    target: list[np.ndarray] = field(default_factory=list)


@dataclass(frozen=True)
class TrackingGame:
    """Parameters of the cooperative tracking game (SI units)."""

    formation: np.ndarray  # (N, 2) reference offsets from the target
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    dt: float = 0.1
    Td: float = 0.02
    w_max: float = 1.0
    a: float = 2.0
    r0: float = 1.0
    R0: float = 1.0
    F: int = 5
    v_max: float = 1.0
    k: tuple[float, float, float, float] = (0.2, 0.3, 1.0, 1.0)

    @property
    def decisions(self) -> np.ndarray:
        return np.array([-self.w_max, 0.0, self.w_max])

    def predicted_target(self, s: TeamState) -> np.ndarray:
        g = s.target
        return 2 * g[-1] - g[-2] if len(g) >= 2 else g[-1]

    def speeds(self, s: TeamState) -> np.ndarray:
        """The target-following speeds ``v_i = xi_i v_ig`` (capped at ``v_max``)."""
        g = np.asarray(s.target[-(self.F + 1) :])
        v_est = (
            float(np.mean(np.linalg.norm(np.diff(g, axis=0), axis=1)) / self.dt)
            if len(g) > 1
            else 0.0
        )
        d_ig = np.linalg.norm(s.p - self.predicted_target(s), axis=1)
        v_ig = v_est + d_ig / self.dt / (1.0 + np.exp(-self.a * (d_ig - self.r0)))
        d_c = np.linalg.norm(s.p - s.p.mean(axis=0), axis=1)
        rho = np.where(d_c > self.R0, d_c / self.R0, 1.0)
        return np.minimum(rho / rho.max() * v_ig, self.v_max)

    def predict(self, s: TeamState, i: int, w: float, v: float) -> np.ndarray:
        """Position of robot ``i`` one sample ahead under decision ``(w, v)``."""
        a0 = s.theta[i] + s.w_prev[i] * self.Td
        T = self.dt - self.Td
        return s.p[i] + np.array(
            [
                s.v_prev[i] * self.Td * np.cos(a0) + v * T * np.cos(a0 + w * T),
                s.v_prev[i] * self.Td * np.sin(a0) + v * T * np.sin(a0 + w * T),
            ]
        )

    def desired_positions(self, s: TeamState, g: np.ndarray) -> np.ndarray:
        """The reference formation scaled and turned onto the leader (robot nearest ``g``)."""
        lead = int(np.argmin(np.linalg.norm(s.p - g, axis=1)))
        ref = self.formation[lead]
        act = s.p[lead] - g
        scale = np.linalg.norm(act) / max(np.linalg.norm(ref), 1e-12)
        phi = np.arctan2(act[1], act[0]) - np.arctan2(ref[1], ref[0])
        R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
        return g + scale * self.formation @ R.T

    def cost_components(self, s: TeamState, decision: tuple[int, ...]) -> np.ndarray:
        """``(N, 4)`` components ``I1 .. I4`` of every robot's cost for one joint decision."""
        n = len(s.p)
        v = self.speeds(s)
        W = self.decisions
        P = np.array([self.predict(s, i, W[decision[i]], v[i]) for i in range(n)])
        g = self.predicted_target(s)
        c = P.mean(axis=0)
        star = self.desired_positions(s, g)
        out = np.zeros((n, 4))
        for i in range(n):
            dists = [np.linalg.norm(P[i] - P[j]) for j in range(n) if j != i]
            dists += list(np.linalg.norm(self.obstacles - P[i], axis=1)) + [
                np.linalg.norm(P[i] - g)
            ]
            out[i] = (
                self.k[0] / max(min(dists), 1e-9),
                self.k[1] * float(np.sum(np.abs(c - P[i]))),
                self.k[2] * float(np.linalg.norm(c - g)),
                self.k[3] * float(np.linalg.norm(P[i] - star[i])),
            )
        return out

    def costs(self, s: TeamState) -> np.ndarray:
        """The cost tensor ``I[i, d_1, .., d_N]`` over all joint decisions."""
        n = len(s.p)
        out = np.zeros((n,) + (3,) * n)
        for d in itertools.product(range(3), repeat=n):
            out[(slice(None), *d)] = self.cost_components(s, d).sum(axis=1)
        return out


def track(
    game: TrackingGame,
    start: np.ndarray,
    target: np.ndarray,
    rule: str = "nash",
) -> dict[str, np.ndarray]:
    """Run the team along the target's sampled positions ``target`` (T, 2).

    Robots move exactly as predicted (unicycle, delay ``Td``); headings are estimated
    from the last two positions (docs/THEORY.md §16).  Returns the positions (T, N, 2), the
    decision indices into ``game.decisions`` (T - 1, N) and the target (T, 2).
    """
    start = np.asarray(start, dtype=float)
    n = len(start)
    if game.formation.shape != (n, 2):
        raise GameError(f"formation needs {n} offsets (N, 2), got shape {game.formation.shape}")
    s = TeamState(start.copy(), np.zeros(n), np.zeros(n), np.zeros(n), [target[0], target[0]])
    g0 = target[0]
    s.theta = np.arctan2(g0[1] - start[:, 1], g0[0] - start[:, 0])
    P, D = [start.copy()], []
    current = (1,) * n
    for k in range(1, len(target)):
        I = game.costs(s)
        d = decide(I, rule, current)
        v = game.speeds(s)
        W = game.decisions
        new = np.array([game.predict(s, i, W[d[i]], v[i]) for i in range(n)])
        step = new - s.p
        moving = np.linalg.norm(step, axis=1) > 1e-12
        s.theta = np.where(moving, np.arctan2(step[:, 1], step[:, 0]), s.theta)
        s.p, s.v_prev, s.w_prev = new, v, W[list(d)]
        s.target = s.target[-game.F :] + [np.asarray(target[k], dtype=float)]
        P.append(new.copy())
        D.append(d)
        current = d
    return {"positions": np.array(P), "decisions": np.array(D), "target": np.asarray(target)}
