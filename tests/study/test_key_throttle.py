"""Guessing experimenter keys costs the server nothing after a budget."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from hrclab.study.app import create_app
from hrclab.study.auth import KeyCheck, KeyThrottled, hash_key

KEY = "correct horse battery staple"


def test_wrong_keys_are_remembered_and_new_ones_throttled():
    check = KeyCheck(hash_key(KEY), budget=3)
    assert check.verify(KEY)  # hashed once (1 of 3), then remembered
    assert not check.verify("guess-0")
    assert not check.verify("guess-0")  # remembered: not hashed again
    assert not check.verify("guess-1")  # 3 of 3
    with pytest.raises(KeyThrottled, match="more than 3 different wrong experimenter keys"):
        check.verify("guess-2")
    assert check.verify(KEY)  # a key that worked keeps working during the flood
    assert not check.verify("guess-1")


def test_the_api_answers_429_once_the_budget_is_spent(tmp_path):
    app = create_app(tmp_path / "s.sqlite", key=KEY)
    app.state.ctx.keys.budget = 2
    with TestClient(app) as client:
        codes = [
            client.get("/api/studies", headers={"X-Study-Key": f"guess-{i}"}).status_code for i in range(3)
        ]
        assert codes == [403, 403, 429]
        assert (
            "try again later"
            in client.get("/api/studies", headers={"X-Study-Key": "x" * 20}).json()["detail"]
        )
        assert client.get("/api/studies", headers={"X-Study-Key": "guess-0"}).status_code == 403
