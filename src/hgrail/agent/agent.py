"""The H-GRAIL agent spine (SPEC §2, §5): ``run_epoch`` and ``run_trial`` call the components in paper order.

One epoch = one attempt at a top goal (competence) or one discovery episode, at most
``max_trials_per_epoch`` trials, starting with a full reset; between trials a partial reset moves the
arm and keeps the objects. One trial = one attempt at one sub-goal by its expert, ending when the
goal-flag state changes, at an anti-trace, or after ``max_trial_steps`` steps.

The agent sees only observations and actions (``perception``, ``image``): never ``info``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Protocol

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from ..seeding import Rngs
from . import goal_matching
from .competence import Competence
from .config import AgentConfig
from .experts import AUTHORS_TRACE_LENGTH, AntiTrace, UtilityModel, mirror_images
from .exploration import CandidatePool, SeenRange, TrialMemory, brownian
from .goal_discovery import GoalRepresentation, GoalRepresentationMap, detect
from .goal_matching import holds, lowest_goal
from .goal_selector import GoalSelector
from .motivation_selector import COMPETENCE, DISCOVERY, MotivationSelector
from .state_selector import StateSelector
from .subgoal_selector import SubGoalSelector, available
from .world_model import WorldModel

__all__ = ["HGrailAgent", "EpochRecord", "TrialRecord", "Discovery"]


@dataclass(frozen=True)
class Discovery:
    """A new GR-M unit: which goal, in which epoch, at which env step (counted by the agent)."""

    goal: int
    epoch: int
    step: int


@dataclass(frozen=True)
class TrialRecord:
    """What one trial did."""

    subgoal: int | None  #: None for a novelty-exploration trial
    start: int  #: goal-flag state at the start
    end: int  #: goal-flag state at the end
    attempt: float  #: 1.0 reached in control, 0.5 reached while exploring, 0 failed
    steps: int


@dataclass
class EpochRecord:
    """What one epoch did."""

    epoch: int
    motivation: str
    goal: int | None  #: top goal (None in discovery epochs)
    start_state: int = 0  #: the State Selector's choice in discovery epochs
    trials: list[TrialRecord] = field(default_factory=list)
    discoveries: list[Discovery] = field(default_factory=list)
    success: bool = False
    temperature: float = float("nan")  #: the Sub-Goal Selector's temperature for the top goal

    @property
    def steps(self) -> int:
        return sum(t.steps for t in self.trials)


class ForwardModel(Protocol):
    """What the experts need of a world model."""

    def predict(self, x: NDArray[np.float64], actions: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def learn(self, x: NDArray[np.float64], a: NDArray[np.float64], x_next: NDArray[np.float64]) -> None: ...


class HGrailAgent:
    """H-GRAIL (and, by its switches, S-GD and Rnd-GD).

    Parameters
    ----------
    config
        The agent configuration (a system preset plus overrides).
    observation_space, action_space
        The env's spaces: a ``Dict(perception, image)`` and a ``Box``.
    rngs
        One generator per component.
    world_model
        A forward model to use instead of the learned one (e.g. an env's exact model).
    skills
        Makes the utility model of a new goal instead of a learned one (the diagnostic oracle).
    slots
        The env's ``perception_slots`` (one row per object, marking its components), for
        ``experts.slot_dropout``; an env that has them perceives object positions relative to the end
        effector (``experts.mirror_traces``). None: no object structure is known.
    """

    def __init__(self, config: AgentConfig, observation_space: gym.spaces.Dict, action_space: gym.spaces.Box,
                 rngs: Rngs, world_model: ForwardModel | None = None,
                 skills: Callable[[int], UtilityModel] | None = None, slots: NDArray | None = None) -> None:
        if not config.experts.trace_length:  # 0 with no env horizon given (hgrail.envs.label_horizon)
            config = replace(config, experts=replace(config.experts, trace_length=AUTHORS_TRACE_LENGTH))
        self.config = config
        self.slots = slots
        self.rngs = rngs
        self.n_obs = int(observation_space["perception"].shape[0])
        self.low = np.asarray(action_space.low, dtype=np.float64)
        self.high = np.asarray(action_space.high, dtype=np.float64)
        self.grm = GoalRepresentationMap()
        self.competence = Competence(config.competence)
        self.motivation_selector = MotivationSelector(config.motivation_selector)
        self.goal_selector = GoalSelector(config.goal_selector)
        self.subgoal_selector = SubGoalSelector(config.subgoal_selector)
        self.state_selector = StateSelector(config.state_selector)
        self.world_model: ForwardModel = world_model or WorldModel(
            self.n_obs, self.low.size, config.experts.world_model_ridge, config.experts.world_model_refit,
            config.experts.world_model_interactions)
        self.candidates = self.candidate_pool()
        self.seen = SeenRange(self.n_obs) if config.experts.novelty_in_seen_range else None
        self.utilities: list[UtilityModel] = []
        self._skills = skills
        self.learning = True
        self.steps = 0
        self.epoch = 0
        self.flags = 0
        self._discoveries: list[Discovery] = []
        self._failed_here: dict[int, int] = {}  # this epoch: flags -> the sub-goals that failed from them
        self._scene: NDArray | None = None  # the camera frame at the last full reset while learning
        self._unrecovered: list[tuple[int, int, NDArray]] = []  # other_goal_unrecovered: (goal, start, x)
        self._failures_in_a_row: dict[tuple[int, int], int] = {}  # forget_contradicted: (goal, start) -> n
        self._record: dict[tuple[int, int], list[int]] = {}  # forget_surprise: (goal, start) -> [s, f]

    def candidate_pool(self) -> CandidatePool:
        """A fresh pool of candidate actions for this agent's action space (an evaluation's own)."""
        return CandidatePool(self.config.experts.n_candidates, self.low, self.high)

    @contextmanager
    def frozen(self, rngs: Rngs, candidates: CandidatePool) -> Iterator[None]:
        """Learning off, drawing from ``rngs`` and ``candidates`` (the evaluation's own, SPEC §7); on exit
        the learning switch, the generators, the candidate pool and the step count are restored, so the
        frozen epochs never change what training does."""
        saved = self.learning, self.rngs, self.candidates, self.steps
        self.learning, self.rngs, self.candidates = False, rngs, candidates
        try:
            yield
        finally:
            self.learning, self.rngs, self.candidates, self.steps = saved

    # ============================================================================================
    def run_epoch(self, env: gym.Env, epoch: int, top: int | None = None) -> EpochRecord:
        """One epoch; ``top`` forces the top goal (evaluation), otherwise the selectors choose."""
        cfg, rngs = self.config, self.rngs
        self.epoch, self._discoveries, self._failed_here = epoch, [], {}
        self._observe(env.reset()[0], reset=True)
        if self.learning and (cfg.motivation_selector.renew_on_scene_change or cfg.experts.recent_share):
            self._look_at_scene()
        # 1. Motivation Selector: discovery or competence (Rnd-GD: always competence).
        if top is not None:
            motivation = COMPETENCE
        elif cfg.use_motivation_selector:
            motivation = self.motivation_selector.select(self.goal_selector.values, rngs.motivation)
        else:
            motivation = COMPETENCE if len(self.grm) else DISCOVERY
        if motivation == DISCOVERY:
            return self._discovery_epoch(env, epoch)
        # 2. Goal Selector: the top goal.
        if top is None:
            top = self.goal_selector.select(rngs.goal)
        record = EpochRecord(epoch, motivation, top)
        record.temperature = self.subgoal_selector.tau(self.competence.competence(top))
        counted = self._counted(top)
        while not holds(self.flags, top) and len(record.trials) < cfg.max_trials_per_epoch:
            if record.trials:
                self._observe(env.reset(options={"partial": True})[0], reset=True)
            # 3. Sub-Goal Selector: which goal to attempt from here; 4. its expert acts.
            record.trials.append(self.run_trial(env, self._practice_subgoal(top), top))
        record.success = holds(self.flags, top)
        if self.learning:
            self.goal_selector.update(top, self.competence.improvement(top), self._counted(top) > counted)
            self._store_unrecovered()
        record.discoveries = self._discoveries
        return record

    def _discovery_epoch(self, env: gym.Env, epoch: int) -> EpochRecord:
        """Return to a state chosen by the State Selector (H-GRAIL), then explore by novelty."""
        cfg = self.config
        start = self.state_selector.select(self.rngs.state) if cfg.use_state_selector else 0
        record = EpochRecord(epoch, DISCOVERY, None, start_state=start)
        given_up = 0  # goals of the start state the return stopped pursuing
        returned = False  # whether a trial was left to explore from there
        explored: TrialMemory | None = None  # the exploration trials' novelty memory
        for trial in range(cfg.max_trials_per_epoch):
            if trial:
                self._observe(env.reset(options={"partial": True})[0], reset=True)
            missing = start & ~self.flags & ~given_up
            if missing:  # first return: pursue the lowest missing goal of the start state with the skills
                goal = lowest_goal(missing)
                trial_record = self.run_trial(env, self._select_subgoal(goal), goal)
                record.trials.append(trial_record)
                if cfg.state_selector.skip_failed_returns and trial_record.end == trial_record.start:
                    given_up |= 1 << goal  # SPEC §5.9: a goal the world may no longer allow
            else:  # then explore
                returned = True
                if explored is None or not cfg.experts.novelty_across_trials:
                    explored = self._novelty_memory(None)
                record.trials.append(self.run_trial(env, None, None, explored))
        record.discoveries = self._discoveries
        if self.learning:
            self._store_unrecovered()
            self.motivation_selector.update(len(record.discoveries))
            if cfg.use_state_selector:
                self.state_selector.update(start, len(record.discoveries), returned)
        return record

    def _counted(self, goal: int) -> int:
        """The outcomes of ``goal`` counted so far (SPEC §5.3), for ``goal_selector.uncounted_no_gain``
        (SPEC §5.9 candidate); 0 while it is off."""
        return self.competence.counted[goal] if self.config.goal_selector.uncounted_no_gain else 0

    def _practice_subgoal(self, top: int) -> int:
        """The sub-goal of a trial of ``top``'s epoch: with ``practice_from_start`` (SPEC §5.9 candidate) and
        ``top``'s expert untrusted, toward the start it was reached from that lacks the fewest goals now,
        then ``top`` itself; otherwise the Sub-Goal Selector's choice."""
        cfg = self.config.subgoal_selector
        starts = self.competence.reached_from[top] if cfg.practice_from_start and self.learning else ()
        if not starts or cfg.mode == "flat" or self.utilities[top].trusted:
            return self._select_subgoal(top)
        missing = min((s & ~self.flags for s in starts), key=lambda m: (m.bit_count(), m))
        return self._select_subgoal(lowest_goal(missing)) if missing else top

    def _select_subgoal(self, top: int) -> int:
        """The Sub-Goal Selector's choice for ``top`` from the current flags (SPEC §5.6); with
        ``feasible_only``, among the goals reached before from a subset of them (SPEC §5.9)."""
        cfg = self.config.subgoal_selector
        allowed = None
        if cfg.feasible_only and not (cfg.feasible_explore and self.rngs.subgoal.random() < cfg.feasible_explore):
            allowed = self._feasible(self.flags)
            allowed |= 1 << top if cfg.feasible_keeps_top else 0
        if cfg.skip_failed_in_epoch and (failed := self._failed_here.get(self.flags, 0)):
            narrowed = (-1 if allowed is None else allowed) & ~failed  # -1: every goal
            if any(holds(narrowed, k) for k in available(self.flags, self.subgoal_selector.n_goals)):
                allowed = narrowed
        return self.subgoal_selector.select(top, self.flags, self.competence.competence(top), self.rngs.subgoal,
                                            allowed)

    # ============================================================================================
    def run_trial(self, env: gym.Env, subgoal: int | None, top: int | None,
                  visited: TrialMemory | None = None) -> TrialRecord:
        """One attempt at ``subgoal`` (None: novelty exploration) within top goal ``top``'s epoch;
        ``visited``: the novelty memory to go on from (a new one by default)."""
        cfg = self.config.experts
        start = self.flags
        visited = visited or self._novelty_memory(subgoal)  # read only while learning
        trace: list[NDArray[np.float64]] = [self.x]
        moves: list[float] = []  # the length of each step in full-speed moves (1 on a 1-D action space)
        utility = self.utilities[subgoal] if subgoal is not None else None
        trusted = utility is not None and utility.trusted  # the trace-count gate (SPEC §5.7)
        lookahead = cfg.lookahead and hasattr(self.world_model, "predict_each")
        # in_control stays False in an exploration trial (no sub-goal, no utility) or before the gate.
        in_control, stall = False, None  # stall: the perception of an anti-trace
        watch = AntiTrace(cfg.anti_trace_steps, cfg.anti_trace_patience, cfg.anti_trace_min_gain)
        walk = [self.low * 0, 0]  # the Brownian move and the steps it is kept (frozen learning)
        for _ in range(self.config.max_trial_steps):
            if self.learning:
                visited.add(self.x)
            # 1. Act: the expert's best candidate, or the most novel one (Brownian when frozen).
            candidates = self.candidates.draw(self.rngs.expert)
            # The predictions serve U_g and novelty search; a frozen expert without trust moves at random.
            predicted = self.world_model.predict(self.x, candidates) if trusted or self.learning else None
            if trusted:
                best, u_best = self._best_candidate(utility, candidates, predicted, lookahead)
                was_in_control, in_control = in_control, bool(u_best >= cfg.certainty_threshold)
                if in_control and not was_in_control:
                    watch.take_control(lambda: float(utility(self.x[None])[0]))
            action = candidates[best] if in_control else self._explore(candidates, predicted, visited, walk)
            x_before = self.x
            obs = env.step(action.astype(np.float32))[0]
            self.steps += 1
            # 2. Perceive: discover new goals, recompute the goal flags.
            self._observe(obs)
            if self.learning:
                self.world_model.learn(x_before, action, self.x)
            trace.append(self.x)
            moves.append(min(math.sqrt(action @ action), 1.0) if action.size > 1 else 1.0)  # math: no ufunc call
            if self.flags != start:
                break
            # 3. Anti-trace: in control, and the perception reached stopped raising U_g.
            if watch.update(in_control, lambda: float(utility(self.x[None])[0])):
                stall = self.x
                if not (cfg.explore_after_anti_trace and (self.learning or cfg.frozen_explore_after_anti_trace)):
                    break
                trusted = in_control = False  # SPEC §5.9: explore on from the stall
        reached = subgoal is not None and holds(self.flags, subgoal)
        attempt = (1.0 if in_control else 0.5) if reached else 0.0
        if self.learning:
            dead_end = self._judged_now(subgoal, start, stall, self._dead_end(subgoal, start, stall, reached,
                                                                              in_control, trace))
            self._learn(start, subgoal, top, attempt, trace, moves, dead_end, action)
        return self._noted(TrialRecord(subgoal, start, self.flags, attempt, len(trace) - 1))

    def _noted(self, trial: TrialRecord) -> TrialRecord:
        """``trial``, kept for ``skip_failed_in_epoch`` (SPEC §5.9 candidate) if it left the flags as they were."""
        if self.config.subgoal_selector.skip_failed_in_epoch and trial.subgoal is not None and trial.end == trial.start:
            self._failed_here[trial.start] = self._failed_here.get(trial.start, 0) | 1 << trial.subgoal
        return trial

    def _feasible(self, flags: int) -> int:
        """The goals reached before from a flag state whose true goals hold in ``flags`` (SPEC §5.9)."""
        cfg = self.config.subgoal_selector
        return self.competence.feasible(flags, cfg.feasible_from_common, cfg.feasible_slack)

    def _novelty_memory(self, subgoal: int | None) -> TrialMemory:
        """A trial's memory for novelty search: of the nearest states in discovery's own exploration trials
        (SPEC §5.9, ``novelty_neighbours``), of all of them in a sub-goal's trial (SPEC §5.7)."""
        cfg = self.config.experts
        return TrialMemory(cfg.novelty_memory, self.n_obs, cfg.novelty_neighbours if subgoal is None else 0)

    def _dead_end(self, subgoal: int | None, start: int, stall: NDArray[np.float64] | None, reached: bool,
                  in_control: bool, trace: list[NDArray[np.float64]]) -> NDArray[np.float64] | None:
        """The perception the sub-goal's U_g labels 0, if any: the stall of an anti-trace, unless the goal
        was reached by exploring on from it (SPEC §5.7, §5.9; with ``explored_stall_negatives``, unless
        it lies outside the success trace); with ``other_goal_negatives``, the perception
        from which the expert, in control, made another goal come true instead (SPEC §5.9 candidate; with
        ``other_goal_dead_ends``, only where the sub-goal was never reached from the flags it left)."""
        cfg = self.config.experts
        if stall is not None and (stall is self.x or not reached):
            return stall
        if stall is not None and cfg.explored_stall_negatives \
                and not any(x is stall for x in trace[-cfg.trace_length - 1:]):
            return stall  # SPEC §5.9 candidate: reached by exploring on, but from too far for the trace
        if in_control and self.flags != start and not reached and self._blames_other_goal(subgoal):
            return trace[-2]  # before the wrong press: the perception after it differs by the lit bit
        return None

    def _blames_other_goal(self, subgoal: int) -> bool:
        """Whether another goal that came true under ``subgoal``'s expert makes a dead end (SPEC §5.9
        candidates): always, or only where the sub-goal was never reached from the flags it left."""
        cfg = self.config.experts
        return cfg.other_goal_negatives or cfg.other_goal_unrecovered or (
            cfg.other_goal_dead_ends and self.flags not in self.competence.reached_from[subgoal])

    def _best_candidate(self, utility: Callable[[NDArray[np.float64]], NDArray[np.float64]],
                        candidates: NDArray[np.float64], predicted: NDArray[np.float64],
                        lookahead: bool) -> tuple[int, float]:
        """The expert's candidate and its U_g: the best predicted perception (SPEC §5.7), or with
        ``lookahead``, when none beats U_g here, the best two-step continuation (SPEC §5.9 candidate)."""
        u = utility(predicted)
        best = int(u.argmax())
        if lookahead and u[best] <= utility(self.x[None])[0]:  # stuck: look two steps ahead
            second = utility(self.world_model.predict_each(predicted, candidates).reshape(-1, self.n_obs))
            best = int(np.maximum(u, second.reshape(len(u), -1).max(axis=1)).argmax())
        return best, u[best]

    def _explore(self, candidates: NDArray[np.float64], predicted: NDArray[np.float64] | None,
                 visited: TrialMemory, walk: list) -> NDArray[np.float64]:
        """Intrinsic move: the most novel candidate while learning, a Brownian move when frozen (SPEC §5.7)."""
        if self.learning:
            assert predicted is not None  # always predicted while learning
            if self.seen is not None:
                predicted = self.seen.clip(predicted)
            return candidates[int(visited.novelty(predicted).argmax())]
        walk[0], walk[1] = brownian(walk[0], walk[1], self.low, self.high, self.rngs.expert)
        return walk[0]

    # ============================================================================================
    def _learn(self, start: int, subgoal: int | None, top: int | None, attempt: float,
               trace: list[NDArray[np.float64]], moves: list[float], stall: NDArray[np.float64] | None,
               action: NDArray[np.float64]) -> None:
        """Update the experts, competence, the Sub-Goal and Goal Selectors, and the archive (``action``: the
        trial's last move)."""
        newly = self.flags & ~start
        self._learn_experts(start, subgoal, newly, trace, moves, stall, action)
        credited = [(subgoal, attempt)] if subgoal is not None else []
        if self.config.competence.credit_exploration:  # SPEC §5.9: a goal met while not its own expert's 0.5
            credited += [(g, 0.5) for g in range(len(self.grm)) if holds(newly, g) and g != subgoal]
        for goal, outcome in credited:
            # Never reached from here: no competence and no Q-update (SPEC §5.3, §5.6), unless the Sub-Goal
            # Selector learns such failures too (SPEC §5.9 candidate).
            counted = self.competence.update(goal, start, outcome)
            if counted and self.config.subgoal_selector.forget_surprise:
                self._record.setdefault((goal, start), [0, 0])[outcome <= 0] += 1
            if counted or self.config.subgoal_selector.learn_uncounted:
                self.subgoal_selector.learn(top if top is not None else goal, start, goal, outcome, self.flags,
                                            self._feasible)
            if counted:
                self.goal_selector.update(goal, self.competence.improvement(goal))
        if self.config.subgoal_selector.forget_contradicted and subgoal is not None:
            self._check_contradiction(subgoal, start, attempt)
        self.subgoal_selector.replay(self.rngs.subgoal, self._feasible)
        self.state_selector.add(self.flags)

    def _check_contradiction(self, goal: int, start: int, attempt: float) -> None:
        """Count the failures in a row of ``goal`` from a start it was reached from; at
        ``forget_contradicted`` of them its preconditions are taken to have changed (SPEC §5.9)."""
        key = (goal, start)
        if attempt > 0 or not self.competence.counts(goal, start, attempt):
            self._failures_in_a_row.pop(key, None)
            return
        n = self._failures_in_a_row[key] = self._failures_in_a_row.get(key, 0) + 1
        cfg = self.config.subgoal_selector
        if n >= cfg.forget_contradicted and (not cfg.forget_surprise or self._surprise(key, n) < cfg.forget_surprise):
            del self._failures_in_a_row[key]
            self._record.pop(key, None)
            self.competence.retract(goal, start)
            self.subgoal_selector.forget(goal, start)

    def _surprise(self, key: tuple[int, int], n: int) -> float:
        """The probability of ``n`` failures in a row given the record from that start before them
        (successes s, failures f; a uniform prior on the success rate, so a Beta(s + 1, f + 1) posterior)."""
        s, f = self._record[key]
        f -= n  # the streak's own failures are in the record
        return math.prod((f + 1 + i) / (s + f + 2 + i) for i in range(n))

    def _learn_experts(self, start: int, subgoal: int | None, newly: int, trace: list[NDArray[np.float64]],
                       moves: list[float], stall: NDArray[np.float64] | None, action: NDArray[np.float64]) -> None:
        """Success traces for every goal that became true; the anti-trace of the sub-goal (SPEC §5.7)."""
        cfg = self.config.experts
        if newly:
            # The states *before* the success (the last one already shows the goal's effect), labelled
            # 1 - k / trace_length, k steps (SPEC §5.9: full-speed moves) before the last of them
            # (``label_last_move``: before the success); SPEC §5.9 adds the post-success state at 1.
            before = np.array(trace[-cfg.trace_length - 1:-1])
            path = np.array(moves[len(moves) - len(before):]) if cfg.label_by_path else np.ones(len(before))
            if not cfg.label_last_move:
                path[-1] = 0.0  # the move that made the goal happen: not counted
            labels = 1.0 - np.cumsum(path[::-1])[::-1] / cfg.trace_length
            pre, pre_labels = before, labels
            if cfg.label_success_state:
                before, labels = np.vstack((before, trace[-1])), np.append(labels, 1.0)
            if cfg.label_predicted_success:  # what U_g is asked about when choosing that move
                predicted = self.world_model.predict(trace[-2], action[None])
                before, labels = np.vstack((before, predicted)), np.append(labels, 1.0)
            if cfg.mirror_traces and self.slots is not None:  # SPEC §5.9 candidate: object-relative perceptions
                images = mirror_images(pre, predicted[0]) if cfg.label_predicted_success \
                    else mirror_images(pre[:-1], pre[-1])  # the last state is its own image
                before, labels = np.vstack((before, images)), np.append(labels, pre_labels[:len(images)])
            for g in range(len(self.grm)):
                if holds(newly, g):
                    self.utilities[g].add_trace(before, labels)
                    self.utilities[g].train(self.rngs.expert)
            self._unrecovered = [u for u in self._unrecovered if not holds(newly, u[0])]
        if stall is not None and cfg.anti_trace_negatives:
            self._store_negative(subgoal, start, stall)  # the perception where U_g stopped growing

    def _store_negative(self, goal: int, start: int, x: NDArray[np.float64]) -> None:
        """Label ``x`` 0 for U_goal, if the trial started where ``goal`` has been reached before (SPEC §5.7)."""
        if start in self.competence.reached_from[goal]:
            self.utilities[goal].add_negative(x)
            self.utilities[goal].train(self.rngs.expert)

    def _judged_now(self, subgoal: int | None, start: int, stall: NDArray[np.float64] | None,
                    dead_end: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
        """The dead end, unless it is another goal's and waits for the epoch's end (``other_goal_unrecovered``)."""
        if dead_end is None or dead_end is stall or not self.config.experts.other_goal_unrecovered:
            return dead_end
        assert subgoal is not None  # another goal came true under an expert's control
        self._unrecovered.append((subgoal, start, dead_end))
        return None

    def _store_unrecovered(self) -> None:
        """At an epoch's end: the other-goal negatives whose sub-goal was not reached again after them
        (``other_goal_unrecovered``), under the anti-trace's rule (from starts it was reached from)."""
        for goal, start, x in self._unrecovered:
            self._store_negative(goal, start, x)
        self._unrecovered = []

    def _observe(self, obs: dict[str, NDArray], reset: bool = False) -> None:
        """Take in an observation; compare frames within a trial only, never across a reset."""
        frame = obs["image"]
        self.x = np.asarray(obs["perception"], dtype=np.float64)
        if self.seen is not None and self.learning:
            self.seen.add(self.x)
        if reset:
            self.flags = goal_matching.flags(frame, self.grm.goals, self.config.goal_matching)
        else:
            change = detect(self._frame, frame, self.config.goal_discovery)
            if change is not None:
                discovering = self.learning and self.config.goals == "discovered"
                if discovering and goal_matching.same_goal(change, self.grm.goals, frame,
                                                           self.config.goal_matching) is None:
                    self._add_goal(change)
                self.flags = goal_matching.flags(frame, self.grm.goals, self.config.goal_matching)
        self._frame = frame

    def _look_at_scene(self) -> None:
        """Compare the frame of this full reset with the last one's (SPEC §5.9): a world that changed
        at rest renews the value of discovery, or makes the experts train on what comes after it."""
        if self._scene is not None and detect(self._scene, self._frame, self.config.goal_discovery) is not None:
            if self.config.motivation_selector.renew_on_scene_change:
                self.motivation_selector.renew()
            if self.config.experts.recent_share:
                for utility in self.utilities:
                    utility.scene_changed()
        self._scene = self._frame

    def preload_goals(self, goals: list[GoalRepresentation]) -> None:
        """Give the agent its goals instead of discovering them (``goals = "given"``)."""
        for goal in goals:
            self._add_goal(goal)

    def _add_goal(self, change: GoalRepresentation) -> None:
        goal = self.grm.add(change, self.epoch)
        self.competence.add_goal()
        self.goal_selector.add_goal()
        self.subgoal_selector.add_goal()
        self.utilities.append(self._skills(goal) if self._skills else
                              UtilityModel(self.n_obs, self.config.experts, self.rngs.init, self.slots))
        self._discoveries.append(Discovery(goal, self.epoch, self.steps))
