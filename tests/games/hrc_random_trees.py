"""Hypothesis strategies for random perfect-information trees (shared by tests/games)."""

from __future__ import annotations

from hypothesis import strategies as st

from hrclab.games import ExplicitGame, GameTree, build_tree


@st.composite
def game_specs(
    draw,
    num_agents: int | None = None,
    max_depth: int = 4,
    max_branching: int = 3,
    root_agent: int | None = None,
    agents_below_root: tuple[int, ...] | None = None,
    payoff_range: int = 3,
):
    """A nested spec for :class:`ExplicitGame`.

    Payoffs are small integers or halves so that ties are frequent on purpose.
    ``root_agent`` fixes the mover at the root, ``agents_below_root`` the movers elsewhere.
    """
    n = draw(st.integers(2, 3)) if num_agents is None else num_agents
    payoff = st.integers(-2 * payoff_range, 2 * payoff_range).map(
        lambda x: x / 2 if x % 3 == 0 else float(x // 2)
    )

    def node(depth: int):
        if depth == max_depth or (depth > 0 and draw(st.integers(0, 4)) == 4):
            return tuple(draw(payoff) for _ in range(n))
        if depth == 0 and root_agent is not None:
            agent = root_agent
        elif depth > 0 and agents_below_root is not None:
            agent = draw(st.sampled_from(agents_below_root))
        else:
            agent = draw(st.integers(0, n - 1))
        k = draw(st.integers(1, max_branching))
        return (agent, {f"a{j}": node(depth + 1) for j in range(k)})

    return node(0)


def trees(**kwargs) -> st.SearchStrategy[GameTree]:
    """Random :class:`GameTree` objects (see :func:`game_specs` for the options)."""
    return game_specs(**kwargs).map(lambda spec: build_tree(ExplicitGame(spec)))
