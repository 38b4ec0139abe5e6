"""Finite Markov decision processes and value iteration (CM §3, Eq. 8; Zakaria et al. 2021).

CM §3 illustrates CM Eq. 6 with reinforcement learning: the method ``M`` is a
Markov decision process (a state ``s``, an action ``A_{2,a}`` of the learning agent, the
successor ``s'`` and the reward ``R(s, A_{2,a})``) and the strategy ``S`` is the
*dominance* strategy, the ``max`` of the Bellman equation (CM Eq. 8):

    V(s) = max_a ( R(s, a) + gamma * V(s') ).

With stochastic transitions ``P(s' | s, a)`` this is the Bellman optimality equation

    V(s) = max_{a legal in s} [ R(s, a) + gamma * sum_{s'} P(s' | s, a) V(s') ],

solved by :func:`value_iteration`. :class:`FiniteMDP` holds the model as numpy arrays;
terminal states are absorbing with value 0 (their actions, if any, are ignored).

>>> mdp = FiniteMDP.from_dict({
...     "start": {"safe": [(1.0, "goal", 1.0)],
...               "risky": [(0.5, "goal", 4.0), (0.5, "start", -1.0)]},
... }, terminal=["goal"])
>>> res = value_iteration(mdp)
>>> res.converged, res.V.round(6).tolist(), res.labels(mdp)
(True, [3.0, 0.0], {'start': 'risky', 'goal': None})
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hrclab.core.game import SequentialGame

__all__ = [
    "BellmanOptimal",
    "FiniteMDP",
    "MDPMethod",
    "VIResult",
    "greedy_policy",
    "policy_evaluation",
    "value_iteration",
]

_ROW_ATOL = 1e-9


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class FiniteMDP:
    """A finite MDP: ``P`` (S, A, S), ``R`` (S, A), ``mask`` (S, A), ``terminal`` (S,).

    * ``P[s, a, t]`` = probability of moving to ``t`` when playing ``a`` in ``s``;
    * ``R[s, a]`` = expected immediate reward of ``a`` in ``s``;
    * ``mask[s, a]`` = whether ``a`` is legal in ``s`` (default: all legal);
    * ``terminal[s]`` = whether ``s`` is terminal (absorbing, value 0; default: none).

    For every legal action of a non-terminal state, ``P[s, a]`` must be a probability
    distribution (non-negative, summing to 1 within ``1e-9``) and ``R[s, a]`` finite; every
    non-terminal state needs a legal action. Entries of illegal actions and terminal states
    are ignored (stored as 0). The arrays are stored as read-only copies.

    >>> FiniteMDP(np.ones((1, 1, 1)), np.zeros((1, 1))).num_states
    1
    >>> FiniteMDP(np.full((2, 1, 2), 0.6), np.zeros((2, 1)))
    Traceback (most recent call last):
    ValueError: P[s=0, a=0] sums to 1.2, not 1
    """

    def __init__(
        self,
        P: Any,
        R: Any,
        mask: Any = None,
        terminal: Any = None,
        states: Sequence[Hashable] | None = None,
        actions: Sequence[Hashable] | None = None,
    ) -> None:
        P = np.array(P, dtype=float)
        R = np.array(R, dtype=float)
        if P.ndim != 3 or P.shape[0] != P.shape[2] or 0 in P.shape:
            raise ValueError(f"P has shape {P.shape}; expected (S, A, S) with S, A >= 1")
        S, A = P.shape[:2]
        if R.shape != (S, A):
            raise ValueError(f"R has shape {R.shape}; expected (S, A) = {(S, A)}")
        mask = np.ones((S, A), dtype=bool) if mask is None else np.array(mask, dtype=bool)
        if mask.shape != (S, A):
            raise ValueError(f"mask has shape {mask.shape}; expected (S, A) = {(S, A)}")
        term = np.zeros(S, dtype=bool) if terminal is None else np.array(terminal, dtype=bool)
        if term.shape != (S,):
            raise ValueError(f"terminal has shape {term.shape}; expected (S,) = {(S,)}")
        states = tuple(range(S)) if states is None else tuple(states)
        actions = tuple(range(A)) if actions is None else tuple(actions)
        if len(states) != S or len(set(states)) != S:
            raise ValueError(f"states must be {S} unique labels, got {len(states)}")
        if len(actions) != A or len(set(actions)) != A:
            raise ValueError(f"actions must be {A} unique labels, got {len(actions)}")
        active = mask & ~term[:, None]
        for s in np.flatnonzero(~term & ~mask.any(axis=1)):
            raise ValueError(f"state {states[s]!r} is not terminal but has no legal action")
        bad = active & ~np.isfinite(P).all(axis=2)
        if bad.any():
            s, a = np.argwhere(bad)[0]
            raise ValueError(f"P[s={s}, a={a}] has non-finite entries")
        bad = active & (P < 0).any(axis=2)
        if bad.any():
            s, a = np.argwhere(bad)[0]
            raise ValueError(f"P[s={s}, a={a}] has negative entries")
        sums = P.sum(axis=2)
        bad = active & (np.abs(sums - 1.0) > _ROW_ATOL)
        if bad.any():
            s, a = np.argwhere(bad)[0]
            raise ValueError(f"P[s={s}, a={a}] sums to {sums[s, a]:.12g}, not 1")
        bad = active & ~np.isfinite(R)
        if bad.any():
            s, a = np.argwhere(bad)[0]
            raise ValueError(f"R[s={s}, a={a}] = {R[s, a]} is not finite")
        P[~active] = 0.0
        R[~active] = 0.0
        mask = mask & ~term[:, None]
        self.P = _readonly(P)
        self.R = _readonly(R)
        self.mask = _readonly(mask)
        self.terminal = _readonly(term)
        self.states = states
        self.actions = actions
        self._sidx = {x: k for k, x in enumerate(states)}
        self._aidx = {x: k for k, x in enumerate(actions)}

    @property
    def num_states(self) -> int:
        return self.P.shape[0]

    @property
    def num_actions(self) -> int:
        return self.P.shape[1]

    def state_index(self, state: Hashable) -> int:
        try:
            return self._sidx[state]
        except KeyError:
            raise KeyError(f"{state!r} is not a state of this MDP") from None

    def action_index(self, action: Hashable) -> int:
        try:
            return self._aidx[action]
        except KeyError:
            raise KeyError(f"{action!r} is not an action of this MDP") from None

    def legal_actions(self, state: Hashable) -> tuple[Hashable, ...]:
        """Labels of the legal actions of ``state`` (``()`` for a terminal state)."""
        s = self.state_index(state)
        return tuple(self.actions[a] for a in np.flatnonzero(self.mask[s]))

    def __repr__(self) -> str:
        return (
            f"FiniteMDP(states={self.num_states}, actions={self.num_actions}, "
            f"terminal={int(self.terminal.sum())})"
        )

    # -- constructors -----------------------------------------------------------------------
    @classmethod
    def from_dict(
        cls,
        transitions: Mapping[Hashable, Mapping[Hashable, Iterable[Sequence[Any]]]],
        terminal: Iterable[Hashable] = (),
    ) -> FiniteMDP:
        """Build from ``{state: {action: [(prob, next_state, reward), ...]}}``.

        ``R(s, a)`` is the expected reward ``sum prob * reward``. A 4-tuple
        ``(prob, next_state, reward, done)`` (Gym's layout) also marks ``next_state``
        terminal when ``done`` is true. States that only appear as successors, or have no
        action, are terminal, and so are the states listed in ``terminal``.
        """
        states: dict[Hashable, None] = dict.fromkeys(transitions)
        actions: dict[Hashable, None] = {}
        term = set(terminal)
        for s, acts in transitions.items():
            for a, outs in acts.items():
                actions.setdefault(a)
                for out in outs:
                    if len(out) not in (3, 4):
                        raise ValueError(
                            f"transition {s!r} --{a!r}--> {out!r} must be (prob, next, reward)"
                            " or (prob, next, reward, done)"
                        )
                    states.setdefault(out[1])
                    if len(out) == 4 and out[3]:
                        term.add(out[1])
        for t in term:
            states.setdefault(t)
        slist, alist = list(states), list(actions)
        sidx = {x: k for k, x in enumerate(slist)}
        aidx = {x: k for k, x in enumerate(alist)}
        S, A = len(slist), max(len(alist), 1)
        P = np.zeros((S, A, S))
        R = np.zeros((S, A))
        mask = np.zeros((S, A), dtype=bool)
        for s, acts in transitions.items():
            for a, outs in acts.items():
                i, j = sidx[s], aidx[a]
                mask[i, j] = True
                for out in outs:
                    p, t, r = float(out[0]), out[1], float(out[2])
                    P[i, j, sidx[t]] += p
                    R[i, j] += p * r
        is_term = np.array([x in term or not mask[k].any() for k, x in enumerate(slist)])
        if not alist:
            alist = ["_"]
        return cls(P, R, mask, is_term, slist, alist)

    @classmethod
    def from_callables(
        cls,
        states: Sequence[Hashable],
        actions: Sequence[Hashable],
        transitions: Callable[[Hashable, Hashable], Iterable[Sequence[Any]] | None],
        is_terminal: Callable[[Hashable], bool] | None = None,
    ) -> FiniteMDP:
        """Build from ``transitions(s, a) -> [(prob, next_state, reward), ...]``.

        ``transitions`` returns ``None`` (or an empty list) for an action illegal in ``s``; it is
        not called for terminal states.
        """
        states, actions = list(states), list(actions)
        sidx = {x: k for k, x in enumerate(states)}
        S, A = len(states), len(actions)
        P = np.zeros((S, A, S))
        R = np.zeros((S, A))
        mask = np.zeros((S, A), dtype=bool)
        term = np.array([bool(is_terminal(s)) if is_terminal else False for s in states])
        for i, s in enumerate(states):
            if term[i]:
                continue
            for j, a in enumerate(actions):
                outs = transitions(s, a)
                if not outs:
                    continue
                mask[i, j] = True
                for p, t, r in outs:
                    if t not in sidx:
                        raise ValueError(f"transition {s!r} --{a!r}--> {t!r}: unknown state")
                    P[i, j, sidx[t]] += float(p)
                    R[i, j] += float(p) * float(r)
        return cls(P, R, mask, term, states, actions)

    @classmethod
    def from_game(cls, game: SequentialGame, agent: int = 0, max_states: int = 1_000_000) -> FiniteMDP:
        """A single-agent :class:`~hrclab.core.game.SequentialGame` as a deterministic MDP.

        The game's states must be hashable and only ``agent`` may move. The reward of a
        move is ``returns(next_state)[agent]`` when the next state is terminal, else 0, so
        with ``gamma = 1`` the value of the initial state is the best return. The initial
        state is state 0.

        >>> from hrclab.games.explicit import ExplicitGame
        >>> mdp = FiniteMDP.from_game(ExplicitGame((0, {"a": (0, {"x": (2,)}), "b": (1,)})))
        >>> value_iteration(mdp).V[0]
        np.float64(2.0)
        """
        root = game.initial_state()
        index: dict[Hashable, int] = {root: 0}
        order = [root]
        edges: list[tuple[int, str, int, float]] = []
        terminal: list[bool] = []
        actions: dict[str, int] = {}
        k = 0
        while k < len(order):
            s = order[k]
            if game.is_terminal(s):
                terminal.append(True)
                k += 1
                continue
            terminal.append(False)
            mover = game.current_agent(s)
            if mover != agent:
                raise ValueError(f"agent {mover} moves in state {s!r}: not a single-agent game")
            for a in game.legal_actions(s):
                t = game.next_state(s, a)
                if t not in index:
                    if len(order) >= max_states:
                        raise ValueError(f"the game has more than max_states = {max_states} states")
                    index[t] = len(order)
                    order.append(t)
                r = float(game.returns(t)[agent]) if game.is_terminal(t) else 0.0
                edges.append((k, a, index[t], r))
                actions.setdefault(a, len(actions))
            k += 1
        S, A = len(order), max(len(actions), 1)
        P = np.zeros((S, A, S))
        R = np.zeros((S, A))
        mask = np.zeros((S, A), dtype=bool)
        for s, a, t, r in edges:
            j = actions[a]
            if mask[s, j]:
                raise ValueError(f"state {order[s]!r} repeats action {a!r}")
            mask[s, j] = True
            P[s, j, t] = 1.0
            R[s, j] = r
        labels = list(actions) or ["_"]
        return cls(P, R, mask, terminal, order, labels)


@dataclass(frozen=True, eq=False)
class VIResult:
    """What :func:`value_iteration` returns.

    * ``V`` (S,): optimal values (0 at terminal states);
    * ``Q`` (S, A): ``R + gamma P V`` for legal actions, ``-inf`` for illegal ones and at
      terminal states;
    * ``policy`` (S,): greedy action index (first legal action within ``atol`` of the
      best), ``-1`` at terminal states;
    * ``iterations``, ``residual`` (last ``max |V_{k+1} - V_k|``), ``converged``.
    """

    V: np.ndarray
    Q: np.ndarray
    policy: np.ndarray
    iterations: int
    residual: float
    converged: bool

    def labels(self, mdp: FiniteMDP) -> dict[Hashable, Hashable | None]:
        """The policy as ``{state label: action label or None}``."""
        return {
            s: (None if a < 0 else mdp.actions[a])
            for s, a in zip(mdp.states, self.policy.tolist(), strict=True)
        }


def _check_gamma(gamma: float) -> float:
    g = float(gamma)
    if not math.isfinite(g) or not 0.0 < g <= 1.0:
        raise ValueError(f"gamma = {gamma} is not allowed: must be in (0, 1]")
    return g


def _backup(mdp: FiniteMDP, V: np.ndarray, gamma: float) -> np.ndarray:
    S, A = mdp.num_states, mdp.num_actions
    Q = mdp.R + gamma * (mdp.P.reshape(S * A, S) @ V).reshape(S, A)
    return np.where(mdp.mask, Q, -np.inf)


def greedy_policy(Q: np.ndarray, mask: np.ndarray, atol: float = 1e-9) -> np.ndarray:
    """Per state, the first legal action whose ``Q`` is within ``atol`` of the best; -1 if none."""
    Qm = np.where(mask, Q, -np.inf)
    best = Qm.max(axis=1, keepdims=True)
    ok = mask & (Qm >= best - atol)
    return np.where(ok.any(axis=1), np.argmax(ok, axis=1), -1)


def value_iteration(
    mdp: FiniteMDP,
    gamma: float = 1.0,
    tol: float = 1e-12,
    max_iter: int = 100_000,
    atol: float = 1e-9,
) -> VIResult:
    """Solve the Bellman optimality equation (CM Eq. 8) by value iteration from ``V = 0``.

    Each iteration applies ``V <- max_a [R + gamma P V]`` to all states at once; it stops
    when ``max |V_{k+1} - V_k| <= tol * max(1, max |V_{k+1}|)`` (``converged=True``) or after
    ``max_iter`` iterations (``converged=False``). The policy is greedy on the final ``Q``
    with the documented tie-break: the first legal action within ``atol`` of the best.

    Convergence: with ``gamma < 1`` the update is a ``gamma``-contraction, so it always
    converges (and ``|V - V*| <= gamma / (1 - gamma) * residual``). ``gamma = 1`` is allowed
    for stochastic shortest-path problems with absorbing terminal states: value iteration
    converges to the unique ``V*`` when some policy reaches a terminal state with
    probability 1 from every state and every policy that does not has return ``-inf`` from
    some state (e.g. every step costs, ``R < 0``) [Bertsekas & Tsitsiklis, 1991]; it also
    converges, in at most (longest path) iterations, when the MDP is acyclic. Otherwise (e.g.
    a cycle with positive reward) the values grow without bound and ``converged`` is False.
    """
    g = _check_gamma(gamma)
    if tol <= 0 or max_iter < 1:
        raise ValueError(f"tol = {tol} must be > 0 and max_iter = {max_iter} >= 1")
    V = np.zeros(mdp.num_states)
    term = mdp.terminal
    residual = math.inf
    converged = False
    it = 0
    with np.errstate(over="ignore", invalid="ignore"):
        while it < max_iter:
            it += 1
            Vn = _backup(mdp, V, g).max(axis=1)
            Vn[term] = 0.0
            residual = float(np.max(np.abs(Vn - V)))
            V = Vn
            if not np.isfinite(residual):
                break
            if residual <= tol * max(1.0, float(np.max(np.abs(V)))):
                converged = True
                break
        Q = _backup(mdp, V, g)
    policy = greedy_policy(Q, mdp.mask, atol)
    return VIResult(V, Q, policy, it, residual, converged)


def policy_evaluation(mdp: FiniteMDP, policy: Any, gamma: float = 1.0) -> np.ndarray:
    """Exact values of ``policy`` by solving ``(I - gamma P_pi) V = R_pi`` (numpy).

    ``policy`` is one action per state (indices, or labels; ignored at terminal states) or
    an (S, A) matrix of action probabilities. Terminal states have value 0. With
    ``gamma = 1`` the policy must reach a terminal state with probability 1 from every
    state (be *proper*), otherwise ``ValueError``.
    """
    g = _check_gamma(gamma)
    S, A = mdp.num_states, mdp.num_actions
    pol = np.asarray(policy, dtype=object if not isinstance(policy, np.ndarray) else None)
    active = ~mdp.terminal
    if pol.ndim == 2:
        pi = np.array(pol, dtype=float)
        if pi.shape != (S, A):
            raise ValueError(f"policy matrix has shape {pi.shape}; expected (S, A) = {(S, A)}")
        if (pi[active] < 0).any() or (np.abs(pi[active].sum(axis=1) - 1) > _ROW_ATOL).any():
            raise ValueError("policy rows of non-terminal states must be distributions")
        if (pi[active] > 0)[~mdp.mask[active]].any():
            raise ValueError("policy gives probability to an illegal action")
    elif pol.ndim == 1 and len(pol) == S:
        pi = np.zeros((S, A))
        for s in np.flatnonzero(active):
            a = pol[s]
            j = int(a) if isinstance(a, int | np.integer) and not isinstance(a, bool) else mdp.action_index(a)
            if not 0 <= j < A or not mdp.mask[s, j]:
                raise ValueError(f"policy plays {a!r} in state {mdp.states[s]!r}, which is illegal")
            pi[s, j] = 1.0
    else:
        raise ValueError(f"policy must have one action per state ({S}) or shape (S, A)")
    P_pi = np.einsum("sa,sat->st", pi, mdp.P)
    R_pi = np.einsum("sa,sa->s", pi, mdp.R)
    idx = np.flatnonzero(active)
    M = np.eye(len(idx)) - g * P_pi[np.ix_(idx, idx)]
    V = np.zeros(S)
    if len(idx):
        if np.linalg.cond(M) > 1e12:
            raise ValueError(
                f"I - gamma P_pi is singular under gamma = {g}: the policy does not reach a "
                "terminal state with probability 1 from every state"
            )
        V[idx] = np.linalg.solve(M, R_pi[idx])
    return V


class MDPMethod:
    """The decision-making method ``M`` = finite MDP (CM Eq. 6, CM §3's RL example).

    ``build`` accepts a :class:`FiniteMDP` (returned as is), a dict for
    :meth:`FiniteMDP.from_dict`, or a single-agent
    :class:`~hrclab.core.game.SequentialGame` (:meth:`FiniteMDP.from_game`).

    >>> from hrclab.core import decide
    >>> spec = {0: {"go": [(1.0, 1, -1.0)], "stay": [(1.0, 0, -2.0)]}}
    >>> decide(spec, MDPMethod(), BellmanOptimal()).result.V.tolist()
    [-1.0, 0.0]
    """

    name = "mdp"

    def __init__(self, agent: int = 0, terminal: Iterable[Hashable] = ()) -> None:
        self.agent = agent
        self.terminal = tuple(terminal)

    def build(self, problem: Any) -> FiniteMDP:
        if isinstance(problem, FiniteMDP):
            return problem
        if isinstance(problem, Mapping):
            return FiniteMDP.from_dict(problem, self.terminal)
        if isinstance(problem, SequentialGame):
            return FiniteMDP.from_game(problem, self.agent)
        raise ValueError(
            f"cannot build an MDP from {type(problem).__name__}: pass a FiniteMDP, a dict or "
            "a single-agent SequentialGame"
        )


class BellmanOptimal:
    """The decision-making strategy ``S`` = Bellman maximisation, CM Eq. 8 ("dominance")."""

    name = "bellman"

    def __init__(
        self, gamma: float = 1.0, tol: float = 1e-12, max_iter: int = 100_000, atol: float = 1e-9
    ) -> None:
        self.gamma = _check_gamma(gamma)
        self.tol = tol
        self.max_iter = max_iter
        self.atol = atol

    def solve(self, model: FiniteMDP) -> VIResult:
        return value_iteration(model, self.gamma, self.tol, self.max_iter, self.atol)

    def __repr__(self) -> str:
        return f"BellmanOptimal(gamma={self.gamma})"
