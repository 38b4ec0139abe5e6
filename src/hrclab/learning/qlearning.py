"""Tabular Q-learning on ``hrclab/Camelot-v0`` and its exact evaluation against C\\*
(``docs/envs.md``).

**The learner** (:func:`train_q`, numpy only, one seeded :class:`numpy.random.Generator`)
sees only what the environment gives: observations, rewards (minus seconds) and the end flags.
Its state is :func:`q_state` of the observation: ``(placed, wrong, human_action)`` -- the board
when the iteration began (cubes placed, cubes in a wrong place) and the human's action just
taken, a Markov state for the paper's constant human (CM §5.4.1) -- so the table has
``(cubes + 1) * W * 3`` rows and the three robot actions as columns: ``W`` rows of wrong cubes,
2 at first, doubled whenever a board holds more wrong cubes than the table has rows for (under
C\\*'s action set the robot corrects each bad action, so ``W`` stays 2; a robot free to act
otherwise piles up wrong cubes while it explores, so bound its episodes with the env's
``max_iterations``).
Undiscounted (gamma = 1, the episode's return is minus its time), epsilon-greedy exploration
with a linear decay from ``epsilon0`` to ``epsilon_min`` over ``decay_fraction`` of the episodes,
step sizes ``alpha = 1 / n(s, a) ** alpha_power`` (``n`` the visits of the pair), ties broken at
random, ``Q`` initialised to ``q_init`` (0: optimistic, every true value is negative).

**The evaluation is exact, not sampled**: :func:`exact_time` is the expected episode time of
a deterministic reaction table ``table[placed, wrong, human_action]`` on the environment's own
rules (:func:`hrclab.scenarios.camelot.episode.play`, every wrong cube counted), by one
linear solve over the board states reachable under it (an absorbing Markov chain; ``inf``
when the table never finishes the puzzle, or lets more than ``MAX_WRONG`` wrong cubes pile
up). For tables in the engines' class (correct after a bad action, good or wait otherwise) it
equals :func:`hrclab.scenarios.camelot.exact.exact_stationary`.
:func:`cstar_time` is C\\*'s exact time with the scenario's engine; :func:`env_optimum` solves
the environment's full MDP (any reaction in any board state) by policy iteration: it equals
C\\*'s time in every cell of the paper's grid (``docs/envs.md``), so C\\* is optimal there too
and a learner free to pick any of the three actions everywhere cannot beat it.

>>> from hrclab.scenarios.camelot import CamelotConfig, HumanModel
>>> cfg, human = CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=20), HumanModel(i1=0.6, i2=0.2)
>>> abs(env_optimum(cfg, human)[0] - cstar_time(cfg, human)) < 1e-9
True
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import gymnasium
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hrclab.envs.camelot import CamelotEnv
from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.episode import play
from hrclab.scenarios.camelot.exact import exact_stationary
from hrclab.scenarios.camelot.policies import CSTAR_REACTIONS, optimal_policy
from hrclab.scenarios.camelot.sweep import paper_grid
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, ROBOT_ACTIONS, CamelotTask

__all__ = [
    "QConfig",
    "QResult",
    "cstar_time",
    "env_optimum",
    "exact_time",
    "greedy_table",
    "optimum_cells",
    "q_state",
    "train_q",
]


class QConfig(BaseModel):
    """Settings of :func:`train_q` (see the module docstring)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    episodes: int = Field(20_000, ge=1, description="training episodes")
    seed: int = Field(0, ge=0, description="seed of the learner's generator and of the env")
    alpha_power: float = Field(0.7, gt=0.5, le=1.0, description="alpha = 1 / n(s, a) ** alpha_power")
    epsilon0: float = Field(1.0, ge=0, le=1, description="initial exploration rate")
    epsilon_min: float = Field(0.05, ge=0, le=1, description="final exploration rate")
    decay_fraction: float = Field(0.5, gt=0, le=1, description="share of episodes over which epsilon decays")
    q_init: float = Field(0.0, le=0, description="initial Q (0 is optimistic: every value is < 0)")
    curve_points: int = Field(40, ge=1, description="points of the learning curve, log-spaced in episodes")
    actions: Literal["cstar", "all"] = Field(
        "cstar", description="cstar: C*'s reactions (correct after bad, good or wait otherwise); all: any"
    )


@dataclass(frozen=True)
class QResult:
    """A trained table: ``q`` and ``visits`` of shape ``(cubes + 1, W, 3, 3)`` (placed, wrong,
    human action, robot action; ``W >= 2``, see the module docstring), the greedy reaction
    ``table`` ``(cubes + 1, W, 3)``, the learning
    curve (episodes done, exact expected time of the greedy policy then), steps and wall time."""

    q: np.ndarray
    visits: np.ndarray
    table: np.ndarray
    curve: tuple[tuple[int, float], ...]
    steps: int
    wall_s: float


def q_state(obs: np.ndarray) -> tuple[int, int, int]:
    """``(placed, wrong, human_action)`` of a ``Camelot-v0`` observation.

    >>> q_state(np.array([1, 2, 1, 0, 1, 1]))
    (1, 1, 2)
    """
    return int(obs[0]), int(obs[5]), int(obs[1])


def greedy_table(q: np.ndarray) -> np.ndarray:
    """The greedy reaction per state (lowest index among ties)."""
    return np.argmax(q, axis=-1).astype(np.int64)


def _human_of(env: CamelotEnv) -> HumanModel:
    if not isinstance(env.human, HumanModel):
        raise ValueError("Q-learning's exact evaluation needs the paper's constant human (a HumanModel)")
    return env.human


def train_q(env: gymnasium.Env, cfg: QConfig | None = None) -> QResult:
    """Q-learning on ``env`` (``hrclab/Camelot-v0``, made by ``gymnasium.make`` or a
    :class:`CamelotEnv`); see the module docstring. The curve uses :func:`exact_time`."""
    cfg = cfg or QConfig()
    base = env.unwrapped
    if not isinstance(base, CamelotEnv):
        raise ValueError(f"env = {env!r} must be hrclab/Camelot-v0 (a CamelotEnv)")
    config, human = base.config, _human_of(base)
    n = config.cubes
    rng = np.random.default_rng(cfg.seed)
    options = [
        [ROBOT_ACTIONS.index(r) for r in (CSTAR_REACTIONS[h] if cfg.actions == "cstar" else ROBOT_ACTIONS)]
        for h in HUMAN_ACTIONS
    ]
    q = np.full((n + 1, 2, 3, 3), -np.inf)
    for h, opts in enumerate(options):
        q[:, :, h, opts] = float(cfg.q_init)  # the reactions outside the action set stay at -inf
    visits = np.zeros((n + 1, 2, 3, 3), dtype=np.int64)
    curve: list[tuple[int, float]] = []
    marks = set(np.unique(np.geomspace(1, cfg.episodes, cfg.curve_points).round().astype(int)).tolist())
    decay = max(1.0, cfg.decay_fraction * cfg.episodes)
    steps = 0
    t0 = time.perf_counter()
    obs, info = env.reset(seed=cfg.seed)
    for k in range(cfg.episodes):
        if k:
            obs, info = env.reset()
        eps = max(cfg.epsilon_min, cfg.epsilon0 + (cfg.epsilon_min - cfg.epsilon0) * k / decay)
        done = info.get("terminated", False)
        s = q_state(obs)
        while not done:
            row = q[s]
            if rng.random() < eps:
                opts = options[s[2]]
                a = opts[int(rng.integers(len(opts)))]
            else:
                best = np.flatnonzero(row == row.max())
                a = int(best[0] if best.size == 1 else best[rng.integers(best.size)])
            obs, r, terminated, truncated, info = env.step(a)
            steps += 1
            s2 = q_state(obs)
            if s2[1] >= q.shape[1]:  # more wrong cubes than the table has rows for: grow it
                q, visits = _grow(q, visits, max(s2[1] + 1, 2 * q.shape[1]), options, cfg.q_init)
                row = q[s]
            target = r if terminated else r + q[s2].max()
            visits[s][a] += 1
            row[a] += (target - row[a]) / visits[s][a] ** cfg.alpha_power
            s, done = s2, terminated or truncated
        if k + 1 in marks or k + 1 == cfg.episodes:
            curve.append((k + 1, exact_time(config, human, greedy_table(q))))
    return QResult(q, visits, greedy_table(q), tuple(curve), steps, time.perf_counter() - t0)


#: Exact evaluations explore boards with at most this many wrong cubes (see :func:`exact_time`).
MAX_WRONG = 64


def _row(table: np.ndarray, state: tuple[int, int], h: int) -> int:
    """The table's reaction on board ``state`` to the human action ``h``: row ``wrong`` of the
    table, its last row for a board with more wrong cubes."""
    return int(table[state[0], min(state[1], table.shape[1] - 1), h])


def _grow(q: np.ndarray, visits: np.ndarray, rows: int, options, q_init: float):
    """``q`` and ``visits`` with ``rows`` wrong-cube rows, the new ones initialised as at the start."""
    n1, w = q.shape[:2]
    q2 = np.full((n1, rows, 3, 3), -np.inf)
    q2[:, :w] = q
    for h, opts in enumerate(options):
        q2[:, w:, h, opts] = float(q_init)
    v2 = np.zeros((n1, rows, 3, 3), dtype=np.int64)
    v2[:, :w] = visits
    return q2, v2


def _chain(
    config: CamelotConfig, human: HumanModel, table: np.ndarray, start: tuple[int, int], max_wrong: int
):
    """Board states reachable from ``start`` under ``table`` and, per state, its outcomes
    ``(probability, seconds, next state or None when solved)``; None if a board with more than
    ``max_wrong`` wrong cubes is reachable."""
    task = CamelotTask(config)
    durations = config.human_durations
    order, index, rows = [start], {start: 0}, []
    i = 0
    while i < len(order):
        state = order[i]
        row: list[tuple[float, float, tuple[int, int] | None]] = []
        for h, (a, p) in enumerate(zip(HUMAN_ACTIONS, human.probs, strict=True)):
            if p <= 0:
                continue
            if task.is_done(task.after_human(state, a)):  # the human solves it: the robot does not act
                row.append((p, durations[a], None))
                continue
            it = play(task, state, a, ROBOT_ACTIONS[_row(table, state, h)])
            nxt = None if task.is_done(it.after) else it.after
            if nxt is not None and nxt not in index:
                if nxt[1] > max_wrong:
                    return None
                index[nxt] = len(order)
                order.append(nxt)
            row.append((p, it.time, nxt))
        rows.append(row)
        i += 1
    return order, index, rows


def _time_from(
    config: CamelotConfig, human: HumanModel, table: np.ndarray, start: tuple[int, int], max_wrong: int
) -> float:
    """Exact expected time from board ``start`` under ``table`` (``inf`` if it never finishes,
    or lets more than ``max_wrong`` wrong cubes pile up)."""
    chain = _chain(config, human, table, start, max_wrong)
    if chain is None:
        return float("inf")
    order, index, rows = chain
    m = len(order)
    A, b = np.eye(m), np.zeros(m)
    reach = np.zeros(m, dtype=bool)  # absorption reachable from the state
    for i, row in enumerate(rows):
        for p, t, nxt in row:
            b[i] += p * t
            if nxt is None:
                reach[i] = True
            else:
                A[i, index[nxt]] -= p
    changed = True
    while changed:
        changed = False
        for i, row in enumerate(rows):
            if not reach[i] and any(nxt is not None and reach[index[nxt]] for _, _, nxt in row):
                reach[i] = changed = True
    if not reach.all():
        return float("inf")
    return float(np.linalg.solve(A, b)[0])


def exact_time(
    config: CamelotConfig, human: HumanModel, table: np.ndarray, max_wrong: int = MAX_WRONG
) -> float:
    """Exact expected episode time of the reaction table ``table[placed, wrong, human_action]``
    (robot action indices, shape ``(cubes + 1, W, 3)`` with ``W >= 1``; a board with ``W`` or
    more wrong cubes uses the last row) from the empty board; ``inf`` if it never finishes the
    puzzle, or if under it a board can hold more than ``max_wrong`` wrong cubes (the solve is
    over the reachable boards, which must be finitely many).

    >>> from hrclab.scenarios.camelot import make_policy
    >>> cfg, human = CamelotConfig(cubes=4, t_h=15, t_r=75), HumanModel(i1=1.0, i2=0.0)
    >>> c1 = make_policy("C1", cfg, human).behaviours[0]
    >>> exact_time(cfg, human, np.stack([np.vstack([c1, c1[-1:]])] * 2, axis=1))
    180.0
    """
    table = np.asarray(table)
    if table.ndim != 3 or table.shape[0] != config.cubes + 1 or table.shape[1] < 1 or table.shape[2] != 3:
        raise ValueError(f"table has shape {table.shape}; expected ({config.cubes + 1}, W, 3) with W >= 1")
    return _time_from(config, human, table, CamelotTask(config).initial_state, max_wrong)


def cstar_time(config: CamelotConfig, human: HumanModel) -> float:
    """C\\*'s exact expected time (value iteration's policy, the scenario's exact engine)."""
    pol = optimal_policy(config, human)
    ag, aw = pol.tables()
    return float(exact_stationary(config, [human], ag[None], aw[None]).mean_time[0])


def env_optimum(
    config: CamelotConfig, human: HumanModel, max_wrong: int = 4, max_rounds: int = 100
) -> tuple[float, np.ndarray]:
    """The optimum of the environment's full MDP (every reaction allowed on every board, each
    wrong cube counted) by policy iteration from "correct after a bad action or while a wrong
    cube is on the board, else good": ``(expected time, reaction table)``, the table of shape
    ``(cubes + 1, max_wrong + 1, 3)``.

    The boards are ``(placed, wrong)`` with ``wrong <= max_wrong`` when an iteration begins (a
    reaction that would leave more is not taken): the optimum over robots that never leave more
    than ``max_wrong`` wrong cubes, an upper bound of the unrestricted one that does not fall as
    ``max_wrong`` grows on the paper's grid (``docs/envs.md``). Improvement keeps the current
    action unless another is better by more than 1e-9 s, so it stops.

    >>> cfg = CamelotConfig(cubes=4, t_h=20, t_r=60, t_r_wait=20)
    >>> round(env_optimum(cfg, HumanModel(i1=0.0, i2=0.1))[0], 6)  # C*'s 3120 s: no shortcut
    3120.0
    """
    if isinstance(max_wrong, bool) or not isinstance(max_wrong, int) or max_wrong < 1:
        raise ValueError(f"max_wrong = {max_wrong!r} is not allowed: an int >= 1")
    n = config.cubes
    task = CamelotTask(config)
    correct = ROBOT_ACTIONS.index("correct")
    table = np.zeros((n + 1, max_wrong + 1, 3), dtype=np.int64)
    table[:, :, 2] = correct
    table[:, 1:, :] = correct  # wrong cubes on the board: remove one
    states = [(p, w) for p in range(n + 1) for w in range(max_wrong + 1) if not task.is_done((p, w))]
    outcomes = {
        (s, h): [play(task, s, a, r) for r in ROBOT_ACTIONS]
        for s in states
        for h, a in enumerate(HUMAN_ACTIONS)
        if not task.is_done(task.after_human(s, a))
    }
    for _ in range(max_rounds):
        value = _values(config, human, table, states, max_wrong)
        changed = False
        for (state, h), its in outcomes.items():
            costs = [it.time + (0.0 if task.is_done(it.after) else value.get(it.after, np.inf)) for it in its]
            cur = int(table[state[0], state[1], h])
            best = int(np.argmin(costs))
            if costs[best] < costs[cur] - 1e-9:
                table[state[0], state[1], h] = best
                changed = True
        if not changed:
            return value[task.initial_state], table
    raise ValueError(f"policy iteration did not settle in {max_rounds} rounds")


def optimum_cells(
    config: CamelotConfig, cells: Sequence[tuple[float, float]] | None = None, max_wrong: int = 4
) -> list[dict[str, float]]:
    """C\\*'s exact expected time and the free-reaction optimum (:func:`env_optimum`) per
    ``(I1, I2)`` cell (default the 65 cells of CM §5.4.3's grid): ``[{"i1", "i2", "cstar",
    "free"}, ...]`` in seconds (``hrclab camelot optimum``; the result is in ``docs/envs.md``).

    >>> cfg = CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=20)
    >>> [round(c["free"] - c["cstar"], 9) for c in optimum_cells(cfg, [(0.0, 0.1), (0.5, 0.2)])]
    [0.0, 0.0]
    """
    out = []
    for i1, i2 in paper_grid(0.1) if cells is None else cells:
        human = HumanModel(i1=i1, i2=i2)
        free = env_optimum(config, human, max_wrong=max_wrong)[0]
        out.append({"i1": float(i1), "i2": float(i2), "cstar": cstar_time(config, human), "free": free})
    return out


def _values(config: CamelotConfig, human: HumanModel, table: np.ndarray, states, max_wrong: int) -> dict:
    """Exact expected time from every board state in ``states`` under ``table``, by one linear
    solve over them: ``inf`` where the puzzle may never be finished (a reachable board from
    which it cannot be, or one with more than ``max_wrong`` wrong cubes)."""
    task = CamelotTask(config)
    durations = config.human_durations
    index = {s: i for i, s in enumerate(states)}
    m = len(states)
    A, b = np.eye(m), np.zeros(m)
    succ: list[list[int]] = [[] for _ in range(m)]
    reach = np.zeros(m, dtype=bool)  # absorption reachable from the state
    escapes = np.zeros(m, dtype=bool)  # a board outside ``states`` is reachable in one iteration
    for i, state in enumerate(states):
        for h, (a, p) in enumerate(zip(HUMAN_ACTIONS, human.probs, strict=True)):
            if p <= 0:
                continue
            if task.is_done(task.after_human(state, a)):
                b[i] += p * durations[a]
                reach[i] = True
                continue
            it = play(task, state, a, ROBOT_ACTIONS[int(table[state[0], state[1], h])])
            b[i] += p * it.time
            if task.is_done(it.after):
                reach[i] = True
            elif it.after in index:
                j = index[it.after]
                A[i, j] -= p
                succ[i].append(j)
            else:
                escapes[i] = True
    changed = True
    while changed:
        changed = False
        for i in range(m):
            if not reach[i] and any(reach[j] for j in succ[i]):
                reach[i] = changed = True
    bad = ~reach | escapes  # never finishes from there (or leaves the boards): inf, and so do
    changed = True  # the boards that may lead there
    while changed:
        changed = False
        for i in range(m):
            if not bad[i] and any(bad[j] for j in succ[i]):
                bad[i] = changed = True
    v = np.full(m, np.inf)
    ok = np.flatnonzero(~bad)
    if ok.size:
        v[ok] = np.linalg.solve(A[np.ix_(ok, ok)], b[ok])
    return dict(zip(states, v.tolist(), strict=True))
