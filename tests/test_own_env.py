"""Issue 14, item 7: the example env of docs/own-env.md meets the contract and hosts the agent."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

DOC = (Path(__file__).resolve().parents[1] / "docs/own-env.md").read_text()
ENV_CODE, RUN_CODE = re.findall(r"```python\n(.*?)```", DOC, re.S)


def namespace() -> dict:
    ns: dict = {}
    exec(compile(ENV_CODE, "docs/own-env.md", "exec"), ns)  # noqa: S102 - the documentation's own code
    return ns


def test_the_page_runs_and_the_agent_discovers_the_switches(capsys):
    ns = namespace()
    seen: list[str] = []
    step = ns["TwoSwitches"].step

    def recorded(self, action):
        out = step(self, action)
        seen.extend(out[4]["events"])
        return out

    ns["TwoSwitches"].step = recorded
    exec(compile(RUN_CODE, "docs/own-env.md", "exec"), ns)  # noqa: S102
    assert len(ns["records"]) == 15 and all(r.steps > 0 for r in ns["records"])
    assert "A" in seen and "B" in seen and seen.index("A") < seen.index("B")  # B only once A was lit
    assert len(ns["agent"].grm) >= 2  # both lights became goals of the agent
    assert "goals discovered" in capsys.readouterr().out


def test_partial_reset_keeps_the_lights_and_the_state_round_trips():
    env = namespace()["TwoSwitches"]()
    env.reset(seed=3)
    env.point = np.array([0.25, 0.45])
    assert env.step(np.zeros(2, np.float32))[4]["events"] == ("A",)
    snapshot = env.get_state()
    env.reset(options={"partial": True})
    assert env.lit == {"A"}
    after_partial = env.step(np.ones(2, np.float32))[0]
    env.set_state(snapshot)
    env.reset(options={"partial": True})
    again = env.step(np.ones(2, np.float32))[0]
    np.testing.assert_array_equal(after_partial["perception"], again["perception"])
    env.reset()
    assert env.lit == set()
