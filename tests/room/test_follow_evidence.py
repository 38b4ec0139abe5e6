"""The F-events of a visit (LF Appendix A, LF Eq. 11) against the human's choice (docs/room.md).

F2 / F3 -- "picking up ... or do not picking up an object from the tray when at least one is
available" -- are evidence about p_f only when the human had a workspace of its own to serve
instead: LF Eq. 10 weighs each event with pi_f(y, a^H), which must depend on y. A human whose
share of the plan is all in its tray takes a tray object whether it leads or follows
(``leader_tasks = "plan"``), so that pick-up is no event.
"""

from __future__ import annotations

import collections

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.fitted import simulated_evidence
from hrclab.scenarios.room.rules import HUMAN, HumanAct, Move, RoomState


def _share_in_tray(cfg: RoomConfig) -> RoomState:
    """W2 and W3 (the human's share) each have their next object in the human's tray; W1 and
    W4 (the robot's) are open."""
    s = RoomState.initial(cfg)
    for w in (1, 2):
        colour = s.right(w, 0)
        s.stock[colour] -= 1
        s.put_tray("H", w, colour)
    return s


def test_a_pick_up_without_a_workspace_of_its_own_is_no_event(cfg) -> None:
    from hrclab.scenarios.room.world import follow_evidence, plan_share

    s = _share_in_tray(cfg)
    share = plan_share(s, ["T6", "T7", "T11", "T12"])  # the plan leaves W2, W3 to the human
    assert share == {1, 2}
    take = [Move(HUMAN, HumanAct.PLACE, 1, 0, s.tray_object("H", 1), "H")]
    assert follow_evidence(s, take, share) == (False, False, False)  # no choice in its share
    assert follow_evidence(s, take) == (False, True, True)  # no plan: W1 / W4 are a choice (F2)
    # W3 open again: a choice in its share -- the pick-up is F2, going to W3 is F3
    s.take(Move(HUMAN, HumanAct.PLACE, 2, 0, s.tray_object("H", 2), "H"))
    assert follow_evidence(s, take, share) == (False, True, True)
    own = [Move(HUMAN, HumanAct.PLACE, 2, 0, s.right(2, 0), "table")]
    assert follow_evidence(s, own, share) == (False, True, False)


def test_a_pure_leader_never_looks_like_a_follower() -> None:
    """P_follow = 0 (it never takes a tray object when it has a workspace of its own), no
    assignments: the robot sees F3 and never F2. Before, the plan-following leader's pick-ups
    from a tray that held its whole share counted as F2 -- 23 F2 against 17 F3 here -- so the
    robot believed a pure leader followed more than half of the time."""
    seen: collections.Counter[str] = collections.Counter()
    for rep in range(3):
        follow, _ = simulated_evidence(RoomConfig(p_follow=0.0, p_error=0.4, p_assign=0.0), seed=5, rep=rep)
        seen.update(str(e) for e in follow)
    assert seen["F3"] >= 5
    assert seen["F2"] == 0, seen
