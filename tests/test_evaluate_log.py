"""agents.evaluate: the per-episode log (an evaluation stopped mid-run resumes; a log of other
models is moved aside, never reused)."""

from __future__ import annotations

import json

import numpy as np

from agents.envs import make_env
from agents.evaluate import evaluate_agents


class _Agent:
    def __init__(self, calls: list):
        self.calls = calls

    def act(self, obs, new_episode=False):
        if new_episode:
            self.calls.append(1)
        return np.zeros(4, dtype=np.float32)


def _run(log, calls, key="k", fail_after=None, episodes=2):
    n = {"eps": 0}

    def make_agent(env):
        return _Agent(calls)

    class Stop(_Agent):
        def act(self, obs, new_episode=False):
            if new_episode:
                n["eps"] += 1
                if n["eps"] > fail_after:
                    raise RuntimeError("stopped")  # a crash mid-evaluation
            return super().act(obs, new_episode)

    agent = (lambda env: Stop(calls)) if fail_after is not None else make_agent
    return evaluate_agents({"still": (agent, lambda kind: make_env((kind,)))}, ("flat",),
                           episodes, 100_000, ("flat",), progress=False, log=log, log_key=key)


def test_a_stopped_evaluation_resumes_from_its_log(tmp_path) -> None:
    log = tmp_path / "episodes.jsonl"
    calls: list = []
    try:
        _run(log, calls, fail_after=1)
    except RuntimeError:
        pass
    lines = log.read_text().splitlines()
    assert json.loads(lines[0]) == {"key": "k"} and len(lines) == 2  # key + the one finished
    calls.clear()
    res = _run(log, calls)
    assert len(calls) == 1  # only the missing episode ran
    assert [e["seed"] for e in res["episodes"]["still"]] == [100_000, 100_001]
    assert len(log.read_text().splitlines()) == 3
    calls.clear()
    res2 = _run(log, calls, key="other models")
    assert len(calls) == 2 and (tmp_path / "episodes.jsonl.old").is_file()
    assert res2["rows"][0]["mean_cost"] == res["rows"][0]["mean_cost"]
