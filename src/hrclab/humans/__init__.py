"""Simulated human models: the leader-follower human (P_follow / P_error) of the boxes room."""

from hrclab.humans.leader_follower import LeaderFollowerHuman, Visit

__all__ = ["LeaderFollowerHuman", "Visit"]
