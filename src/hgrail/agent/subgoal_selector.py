"""Sub-Goal Selector (SPEC §5.6): one tabular Q-learner per top goal over goal-flag states.

A flag state is the bitmask of the known goals that hold (bit g set when goal g is achieved), so a
newly discovered goal (false everywhere it was never seen) leaves every existing state unchanged.
Actions in a state are the known goals not achieved there, the top goal included ("try it directly").

After each trial: ``Q_g[s, k] += alpha (r + gamma max_k' Q_g[s', k'] - Q_g[s, k])`` with
``r = [top goal achieved] * attempt``; no bootstrap once the top goal holds. Selection is a softmax
whose temperature follows the top goal's competence (ICDL 2022, self-regulated exploration):
``tau = tau_min + (1 - C_g)(tau_max - tau_min)``. With ``feasible_only`` (SPEC §5.9) the agent passes the
goals reached before from a subset of the current flags, and the draw is among those.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from .goal_matching import holds
from .softmax import sample_softmax

__all__ = ["SubGoalSelectorConfig", "SubGoalSelector", "temperature", "q_update", "greedy_chain", "SubGoalMode"]

SubGoalMode = Literal["modulated", "fixed", "flat"]
Feasible = Callable[[int], int]  # flag state -> bitmask of the goals feasible there


@dataclass(frozen=True)
class SubGoalSelectorConfig:
    """Sub-Goal Selector Q-learning."""

    alpha: float = 0.1
    """Q-learning rate."""
    gamma: float = 0.6
    """Discount."""
    tau_min: float = 0.01
    """Temperature at full competence."""
    tau_max: float = 0.2
    """SPEC §5.9: temperature at zero competence (SPEC §5.6: 0.6; the authors' code also carries 0.2)."""
    mode: SubGoalMode = "modulated"
    """modulated (H-GRAIL), fixed (ablation: tau = tau_fixed) or flat (ablation: always the top goal)."""
    tau_fixed: float = 0.1
    """Temperature of the fixed-temperature ablation."""
    learn_all_top_goals: bool = True
    """SPEC §5.9: every top goal's Q-learner learns from every counted trial (off-policy)."""
    replay: int = 8
    """SPEC §5.9: counted sub-goal transitions replayed (Dyna-style) after each trial; 0: none."""
    replay_memory: int = 500
    """Most recent counted transitions kept for replay."""
    feasible_only: bool = True
    """SPEC §5.9: choose among the goals reached before from a flag state whose true goals all hold
    now (a precondition without negation only asks for goals to hold), when there is any."""
    feasible_keeps_top: bool = False
    """SPEC §5.9 candidate: with ``feasible_only``, the top goal itself stays among the choices ("try it
    directly", SPEC §5.6) wherever it was never reached from."""
    feasible_from_common: bool = False
    """SPEC §5.9 candidate (measured, not adopted): with ``feasible_only``, a goal is feasible where the
    flags true in *every* start it was reached from hold (their intersection), not only where one whole
    start holds. A goal first reached from a deep archived state, many buttons lit, is otherwise masked
    until all of them are lit again, and its chain presses every one (generated dev-101, seed 13: "grab"
    tested 1/20 at epoch 450)."""
    feasible_slack: int = 0
    """SPEC §5.9 candidate: with ``feasible_only``, a goal is feasible also where all but this many of the
    goals true in a start it was reached from hold. A goal first reached from a deep archived start is
    otherwise allowed only where every goal lit there is lit again, and its chain presses them all; with a
    slack of 1 it is tried where one of them is missing, and each success records the smaller start
    (0: every one must hold)."""
    feasible_explore: float = 0.1
    """SPEC §5.9: with ``feasible_only``, the probability that a draw ignores the mask, so that starts a
    change made possible (or that a negated precondition allows) are still tried, also where there are
    no exploration trials to find them (0: the mask always holds)."""
    feasible_shaping: float = 0.0
    """SPEC §5.9 candidate: potential-based shaping (Ng et al. 1999) of every top goal's Q-learning with
    phi_top(s) = ``feasible_shaping`` where the top goal is feasible (reached before from a flag state
    whose true goals all hold in s), else 0: a transition earns gamma phi(s') - phi(s), so a chain that
    leads to where a deep goal can be tried is learned before that goal is reached often (0: off)."""
    learn_uncounted: bool = False
    """SPEC §5.9 candidate: a failure from a flag state the sub-goal was never reached from (not counted
    by SPEC §5.3) still updates Q, so the selector learns not to spend trials on it there."""
    forget_contradicted: int = 5
    """SPEC §5.9 (0 in hgrail-authors): after this many counted failures in a row of a goal from a flag state it was
    reached from, its preconditions there are taken to have changed: that start leaves the goal's record
    (SPEC §5.3), and the goal's Q-values in it as a sub-goal, for every top goal, with the transitions
    kept for replay that tried it from there, are forgotten. Values learned before an unseen change of
    preconditions otherwise live on in states the agent seldom visits, and frozen tests that go there
    try the goal again and again (0: off)."""
    forget_surprise: float = 0.0
    """SPEC §5.9 candidate: with ``forget_contradicted``, a start is forgotten only once its failures in a
    row are also less likely than this under the goal's own record from there: with s successes and f
    failures before them and a uniform prior on the success rate, n failures have probability
    prod_{i<n} (f + 1 + i) / (s + f + 2 + i). One lucky success is weak evidence that the goal can be
    reached from a start, twenty are strong; an expert still learning fails often where nothing changed
    (0: the count alone)."""

    practice_from_start: bool = False
    """SPEC §5.9 candidate: while learning, an epoch whose top goal's expert is not yet trusted
    (``experts.min_traces``) first restores the start it was reached from that lacks the fewest goals
    now (the missing ones lowest first, each pursued with its own sub-goals, as a discovery epoch returns to
    its start), then attempts the top goal from there. A goal met late, once, by exploration from a deep
    start is otherwise allowed by ``feasible_only`` only there, and sub-goals drawn from untrained values
    seldom lead back to it, so its first traces never come (off: the Sub-Goal Selector alone)."""
    borrow_subset_values: bool = False
    """SPEC §5.9 candidate: where a top goal's values of the goals available in a flag state are all 0
    (a state it never learned in), the draw and the bootstrap of the Q-update use the values learned in
    the largest flag states that are subsets of it (the elementwise max over them), since buttons latch
    and most lit ones are irrelevant to a chain. Tabular values do not generalise across flag states:
    with eight free buttons, a test of a goal at the end of a chain soon reaches states whose values are
    all 0, draws uniformly and presses buttons until its trials run out (dev-622, G10 at epoch 950 of
    2000: 3 of 30 tests; off: each state's own values, SPEC §5.6)."""
    relative_values: bool = False
    """SPEC §5.9 candidate: the draw's softmax reads a flag state's values divided by their maximum
    (where it is above 0), so the temperature weighs how much worse than the best each sub-goal is. With
    gamma = 0.6 a goal k sub-goals from the end of a learned chain is valued about 0.6^k, and at the
    temperature of a goal still being learned (tau near tau_max) the next step of a five-deep chain
    (0.6^4 = 0.13) is drawn little more often than a button the chain does not need (SPEC §5.6: the
    values as they are)."""
    skip_failed_in_epoch: bool = False
    """SPEC §5.9 candidate: within an epoch, a sub-goal whose trial left the flags as they were is not
    drawn again from those flags (unless nothing else is available). A failure changes nothing the draw
    reads: the flags are the same, and in a frozen test the values too, so a test can spend its eight
    trials on one sub-goal its expert cannot reach from there (dev-622, seed 11, with
    ``relative_values``: 70 anti-traces of one button from one flag state in 30 tests; off: each draw
    alone)."""
    failure_ends_chain: bool = False
    """SPEC §5.9 candidate (measured, not adopted): a trial that left the flags as they were is learned as
    the end of its chain (target 0, no bootstrap), so Q of a sub-goal estimates one attempt's worth, not
    that of retrying it. With the bootstrap a failure's target is gamma times the state's best value,
    often the failing sub-goal's own: success rate p gives Q = p / (1 - gamma (1 - p)), 0.45 at p = 1/4,
    above a reliable chain two sub-goals longer, and a frozen test retries it (dev-620, seed 17, with
    ``relative_values``: G7 tried 81 times from G1..G5 in 30 tests, 4 training trials there; off: SPEC
    §5.6)."""

    def __post_init__(self) -> None:
        if not 0 < self.alpha <= 1 or not 0 <= self.gamma < 1 or self.mode not in get_args(SubGoalMode):
            raise ValueError("subgoal_selector: alpha in (0, 1], gamma in [0, 1), mode modulated|fixed|flat")
        if self.replay < 0 or self.replay_memory < 1 or self.feasible_shaping < 0 or self.feasible_slack < 0 \
                or self.forget_contradicted < 0 or not 0 <= self.forget_surprise < 1:
            raise ValueError("subgoal_selector: replay >= 0, replay_memory >= 1, feasible_shaping >= 0, "
                             "feasible_slack >= 0, forget_contradicted >= 0 and forget_surprise in [0, 1)")
        if not 0 <= self.feasible_explore <= 1:
            raise ValueError("subgoal_selector: feasible_explore in [0, 1]")
        if not 0 < self.tau_min <= self.tau_max or self.tau_fixed <= 0:
            raise ValueError("subgoal_selector: need 0 < tau_min <= tau_max and tau_fixed > 0")


def temperature(competence: float, tau_min: float, tau_max: float) -> float:
    """``tau_min + (1 - C)(tau_max - tau_min)``.

    Examples
    --------
    >>> round(temperature(0.5, 0.01, 0.6), 3)
    0.305
    """
    return tau_min + (1.0 - competence) * (tau_max - tau_min)


def q_update(q: float, reward: float, next_max: float, alpha: float, gamma: float) -> float:
    """One Q-learning step toward ``reward + gamma * next_max``."""
    return q + alpha * (reward + gamma * next_max - q)


def available(state: int, n_goals: int) -> list[int]:
    """Goals not achieved in ``state``."""
    return [k for k in range(n_goals) if not holds(state, k)]


@dataclass
class SubGoalSelector:
    """Q-tables ``q[(top goal, state)] -> values over goals``, created on first visit."""

    config: SubGoalSelectorConfig = field(default_factory=SubGoalSelectorConfig)
    n_goals: int = 0
    q: dict[tuple[int, int], NDArray[np.float64]] = field(default_factory=dict)
    memory: list[tuple[int, int, int, float, int]] = field(default_factory=list)
    """Recent counted transitions ``(top, state, subgoal, attempt, next_state)`` for replay."""
    learned: dict[int, dict[int, None]] = field(default_factory=dict)
    """Per top goal, the flag states where a value was raised above 0 (in order), kept for ``borrow_subset_values``."""

    def add_goal(self) -> None:
        """Every table grows by one action, valued 0."""
        self.n_goals += 1

    def row(self, top: int, state: int) -> NDArray[np.float64]:
        """Q-values of all goals in ``state`` for top goal ``top`` (grown to the known goals)."""
        row = self.q.get((top, state))
        if row is None or len(row) < self.n_goals:
            grown = np.zeros(self.n_goals)
            if row is not None:
                grown[: len(row)] = row
            self.q[(top, state)] = row = grown
        return row

    def select(self, top: int, state: int, competence: float, rng: np.random.Generator,
               allowed: int | None = None) -> int:
        """The sub-goal to attempt from ``state``; with ``allowed`` (a goal bitmask), among those of the
        available goals it holds, if any."""
        if self.config.mode == "flat":
            return top
        actions = available(state, self.n_goals)
        if allowed is not None:
            actions = [k for k in actions if holds(allowed, k)] or actions
        values = self.values(top, state, actions)
        if self.config.relative_values and (best := values.max()) > 0:
            values = values / best
        return actions[sample_softmax(values, self.tau(competence), rng)]

    def values(self, top: int, state: int, actions: list[int]) -> NDArray[np.float64]:
        """``top``'s values of ``actions`` in ``state``; with ``borrow_subset_values``, where they are all 0,
        those of the largest learned proper subsets of ``state`` that value any of them (their elementwise max)."""
        own = self.row(top, state)[actions]
        if not self.config.borrow_subset_values or own.any():
            return own
        best, size = own, -1
        for s in self.learned.get(top, ()):
            n = s.bit_count()
            if s & ~state or s == state or n < size:
                continue
            values = self.row(top, s)[actions]
            if values.any():
                best, size = (np.maximum(best, values) if n == size else values), n
        return best

    def tau(self, competence: float) -> float:
        """Selection temperature for a top goal of competence ``competence``."""
        c = self.config
        return c.tau_fixed if c.mode == "fixed" else temperature(competence, c.tau_min, c.tau_max)

    def update(self, top: int, state: int, subgoal: int, attempt: float, next_state: int,
               feasible: Feasible | None = None) -> None:
        """Learn from one trial: ``state --subgoal--> next_state`` with outcome ``attempt`` (``feasible``:
        the goals feasible in a flag state, for ``feasible_shaping``)."""
        done = holds(next_state, top)
        reward = attempt if done else 0.0
        if self.config.feasible_shaping and feasible is not None:
            phi = self.config.feasible_shaping
            after = 0.0 if done else phi * holds(feasible(next_state), top)  # a reached top goal ends the chain
            reward += self.config.gamma * after - phi * holds(feasible(state), top)
        nxt = available(next_state, self.n_goals)
        ends = done or not nxt or (self.config.failure_ends_chain and next_state == state)
        next_max = 0.0 if ends else float(self.values(top, next_state, nxt).max())
        row = self.row(top, state)
        row[subgoal] = q_update(row[subgoal], reward, next_max, self.config.alpha, self.config.gamma)
        if self.config.borrow_subset_values and row[subgoal] > 0:
            self.learned.setdefault(top, {})[state] = None

    def learners(self, top: int, state: int) -> list[int]:
        """The top goals that learn from a trial of ``top``'s epoch started in ``state``: with
        ``learn_all_top_goals`` every goal not achieved there (off-policy), else ``top`` alone."""
        return available(state, self.n_goals) if self.config.learn_all_top_goals else [top]

    def learn(self, top: int, state: int, subgoal: int, attempt: float, next_state: int,
              feasible: Feasible | None = None) -> None:
        """Learn from one counted trial of ``top``'s epoch, and keep it for replay."""
        for t in self.learners(top, state):
            self.update(t, state, subgoal, attempt, next_state, feasible)
        if self.config.replay:
            self.remember(top, state, subgoal, attempt, next_state)

    def remember(self, top: int, state: int, subgoal: int, attempt: float, next_state: int) -> None:
        """Keep a counted transition for replay (the oldest goes beyond ``replay_memory``)."""
        self.memory.append((top, state, subgoal, attempt, next_state))
        del self.memory[: max(0, len(self.memory) - self.config.replay_memory)]

    def forget(self, goal: int, state: int) -> None:
        """Forget what was learned of ``goal`` as a sub-goal in flag state ``state``: its Q-value there for
        every top goal, and the kept transitions that attempted it from there (``forget_contradicted``)."""
        for top in range(self.n_goals):
            row = self.q.get((top, state))
            if row is not None and goal < len(row):
                row[goal] = 0.0
        self.memory = [m for m in self.memory if not (m[1] == state and m[2] == goal)]

    def replay(self, rng: np.random.Generator, feasible: Feasible | None = None) -> None:
        """Replay ``replay`` remembered transitions into the Q-tables of their learners. Values then
        travel back along a chain of sub-goals in a few trials instead of one step per visit (Dyna-Q,
        Sutton 1990)."""
        if not self.config.replay or not self.memory:
            return
        for i in rng.integers(0, len(self.memory), self.config.replay):
            top, state, subgoal, attempt, next_state = self.memory[i]
            for t in self.learners(top, state):
                self.update(t, state, subgoal, attempt, next_state, feasible)


def greedy_chain(selector: SubGoalSelector, top: int, max_len: int = 8) -> list[int]:
    """The learned curriculum of ``top``: greedy sub-goals from the all-false state, assuming each succeeds."""
    state, chain = 0, []
    while not holds(state, top) and len(chain) < max_len:
        actions = available(state, selector.n_goals)
        row = selector.row(top, state)
        best = row[actions].max()
        # On a tie the goal itself wins: an untrained row means "try it directly", not "the lowest id".
        k = top if row[top] == best else actions[int(np.argmax(row[actions]))]
        chain.append(k)
        state |= 1 << k
    return chain
