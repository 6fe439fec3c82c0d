"""Hand-computed checks of the agent's maths (SPEC §5): selectors, competence, discovery, matching, experts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hgrail.agent.competence import Competence, CompetenceConfig, competence_improvement
from hgrail.agent.experts import ExpertConfig, UtilityModel, _sigmoid_of_sum
from hgrail.agent.exploration import TrialMemory, candidate_actions, novelty
from hgrail.agent.goal_discovery import GoalDiscoveryConfig, GoalRepresentation, changed_mask, detect
from hgrail.agent.goal_matching import GoalMatchingConfig, flags, is_achieved, mismatch, same_goal
from hgrail.agent.goal_selector import GoalSelector, GoalSelectorConfig
from hgrail.agent.motivation_selector import COMPETENCE, DISCOVERY, MotivationSelector, MotivationSelectorConfig
from hgrail.agent.softmax import sample_softmax, softmax
from hgrail.agent.state_selector import StateSelector, StateSelectorConfig, state_weights
from hgrail.agent.subgoal_selector import (
    SubGoalSelector,
    SubGoalSelectorConfig,
    greedy_chain,
    q_update,
    temperature,
)
from hgrail.agent.world_model import WorldModel

E = math.e


# --- softmax ---------------------------------------------------------------------------------------
def test_softmax_large_values_exact():
    p = softmax([1000.0, 1001.0], 1.0)
    assert p == pytest.approx([1 / (1 + E), E / (1 + E)], abs=1e-15)
    assert p.sum() == pytest.approx(1.0, abs=1e-15)


def test_softmax_no_overflow_at_low_temperature():
    # 1e5 / 0.01 = 1e7: exp would overflow without the max subtraction (and warnings are errors here).
    p = softmax([1e5, 0.0, -1e5], 0.01)
    assert p.tolist() == [1.0, 0.0, 0.0]
    q = softmax([1e5, 1e5 - 0.01], 0.01)  # a difference of exactly 1 after scaling
    assert q == pytest.approx([E / (1 + E), 1 / (1 + E)], rel=1e-6)
    assert np.all(np.isfinite(q))


def test_softmax_equal_and_single():
    assert softmax([3.0, 3.0, 3.0, 3.0], 0.02).tolist() == [0.25] * 4
    assert softmax([-7.0], 0.5).tolist() == [1.0]


@pytest.mark.parametrize("tau", [0.0, -1.0])
def test_softmax_rejects_non_positive_temperature(tau):
    with pytest.raises(ValueError):
        softmax([1.0, 2.0], tau)


def test_sample_softmax_frequencies():
    rng = np.random.default_rng(0)
    values = [0.0, math.log(2.0), math.log(3.0)]  # tau 1 -> p = 1/6, 2/6, 3/6
    n = 60_000
    counts = np.bincount([sample_softmax(values, 1.0, rng) for _ in range(n)], minlength=3)
    assert counts.sum() == n
    np.testing.assert_allclose(counts / n, [1 / 6, 2 / 6, 3 / 6], atol=0.01)


def test_sample_softmax_degenerate():
    rng = np.random.default_rng(1)
    assert {sample_softmax([0.0, 1e5, 0.0], 0.01, rng) for _ in range(200)} == {1}
    assert {sample_softmax([5.0], 0.3, rng) for _ in range(20)} == {0}


# --- competence ------------------------------------------------------------------------------------
@pytest.mark.parametrize(("buffer", "expected"), [
    ([0.0], 0.0),
    ([], 0.0),
    ([0.0, 1.0], 1.0),
    ([1.0, 0.0], 0.0),
    ([0.0, 0.0, 1.0, 1.0, 1.0], 1.0 - 1.0 / 3.0),  # half = 2: newest [1, 1], oldest [0, 0, 1]
    ([0.0, 0.5, 1.0, 1.0, 0.5, 1.0], 2.5 / 3 - 0.5),  # newest [1, .5, 1], oldest [0, .5, 1]
    ([1.0, 1.0, 0.0, 0.0], 0.0),  # a decline is not an improvement
    ([0.0, 0.5, 0.5, 1.0], 0.75 - 0.25),
])
def test_competence_improvement_known(buffer, expected):
    assert competence_improvement(buffer) == pytest.approx(expected, abs=1e-12)


def test_competence_buffer_starts_at_zero():
    c = Competence()
    c.add_goal()
    c.add_goal()
    assert c.buffers == [[0.0], [0.0]]
    assert c.competence(0) == 0.0
    assert c.improvement(0) == 0.0


def test_competence_window_trims_oldest():
    c = Competence()
    c.add_goal()
    for i in range(25):
        assert c.update(0, 0, 1.0 if i % 5 else 0.5)
    assert len(c.buffers[0]) == 20
    # the 20 newest of the 25 outcomes (i = 5..24); the initial 0 is gone
    expected = [1.0 if i % 5 else 0.5 for i in range(5, 25)]
    assert c.buffers[0] == expected
    assert c.competence(0) == pytest.approx(np.mean(expected))

    small = Competence(CompetenceConfig(window=3))
    small.add_goal()
    for outcome in (1.0, 0.5, 1.0, 0.0):  # all from start 0, reached there first
        small.update(0, 0, outcome)
    assert small.buffers[0] == [0.5, 1.0, 0.0]


def test_competence_window_validation():
    with pytest.raises(ValueError):
        CompetenceConfig(window=1)


def test_competence_never_reached_from_here_rule():
    c = Competence()
    c.add_goal()
    # a failure from a start state where the goal was never reached: not counted
    assert c.update(0, 0b10, 0.0) is False
    assert not c.counts(0, 0b10, 0.0)
    assert c.buffers[0] == [0.0]
    # a success from that state counts, and remembers the state
    assert c.counts(0, 0b10, 0.5)
    assert c.update(0, 0b10, 0.5) is True
    assert c.buffers[0] == [0.0, 0.5]
    assert c.reached_from[0] == {0b10}
    # now failures from there count
    assert c.counts(0, 0b10, 0.0)
    assert c.update(0, 0b10, 0.0) is True
    assert c.buffers[0] == [0.0, 0.5, 0.0]
    # but not from another state where it was never reached
    assert c.update(0, 0b00, 0.0) is False
    assert c.buffers[0] == [0.0, 0.5, 0.0]
    assert c.competence(0) == pytest.approx(0.5 / 3)
    # goals are independent
    c.add_goal()
    assert c.update(1, 0b10, 0.0) is False
    assert c.buffers[1] == [0.0]


# --- Goal Selector ---------------------------------------------------------------------------------
def test_goal_selector_update_by_hand():
    gs = GoalSelector()
    gs.add_goal()
    gs.add_goal()
    assert gs.values == [0.0, 0.0]
    gs.update(0, 0.5)  # 0 + 0.3 (0.5 - 0)
    assert gs.values[0] == pytest.approx(0.15)
    gs.update(0, 0.5)  # 0.15 + 0.3 (0.5 - 0.15)
    assert gs.values[0] == pytest.approx(0.255)
    gs.update(0, 0.0)  # 0.255 * 0.7
    assert gs.values[0] == pytest.approx(0.1785)
    gs.update(1, 1.0)
    assert gs.values == pytest.approx([0.1785, 0.3])


def test_goal_selector_select():
    rng = np.random.default_rng(2)
    gs = GoalSelector(GoalSelectorConfig(beta=0.5, tau=0.02))
    for _ in range(3):
        gs.add_goal()
    gs.values = [0.0, 0.5, 0.0]  # 25 / tau-units apart: practically always goal 1
    assert {gs.select(rng) for _ in range(300)} == {1}
    uniform = GoalSelector(GoalSelectorConfig(mode="random"))
    for _ in range(3):
        uniform.add_goal()
    uniform.values = [0.0, 10.0, 0.0]
    counts = np.bincount([uniform.select(rng) for _ in range(3000)], minlength=3)
    assert counts.min() > 850


@pytest.mark.parametrize("kwargs", [{"beta": 0.0}, {"beta": 1.5}, {"tau": 0.0}, {"mode": "greedy"}])
def test_goal_selector_config_validation(kwargs):
    with pytest.raises(ValueError):
        GoalSelectorConfig(**kwargs)


# --- Motivation Selector ---------------------------------------------------------------------------
def test_motivation_forced_discovery_without_goals():
    ms = MotivationSelector()
    rng = np.random.default_rng(3)
    ms.discovery_value = -100.0  # even a hopeless discovery value cannot beat "no goal known"
    assert {ms.select([], rng) for _ in range(50)} == {DISCOVERY}


def test_motivation_update_by_hand():
    ms = MotivationSelector()
    assert ms.discovery_value == 1.0
    ms.update(2)  # 1 + 0.3 (2 - 1)
    assert ms.discovery_value == pytest.approx(1.3)
    ms.update(0)  # 1.3 * 0.7
    assert ms.discovery_value == pytest.approx(0.91)
    ms.update(0)
    assert ms.discovery_value == pytest.approx(0.637)
    custom = MotivationSelector(MotivationSelectorConfig(beta=0.5, initial_discovery_value=0.2))
    assert custom.discovery_value == 0.2
    custom.update(1)
    assert custom.discovery_value == pytest.approx(0.6)


def test_motivation_select_probabilities():
    ms = MotivationSelector()  # V_D = 1.0, tau 0.05
    rng = np.random.default_rng(4)
    n = 20_000
    # V_C = max(q) = 0.95: P(discovery) = e / (1 + e)
    share = sum(ms.select([0.95, 0.0, 0.3], rng) == DISCOVERY for _ in range(n)) / n
    assert share == pytest.approx(E / (1 + E), abs=0.015)
    ms.discovery_value = 0.0
    assert {ms.select([1.0], rng) for _ in range(200)} == {COMPETENCE}


# --- Sub-Goal Selector -----------------------------------------------------------------------------
def test_q_update_by_hand():
    # 0.5 + 0.1 (1 + 0.6 * 0.8 - 0.5) = 0.598
    assert q_update(0.5, 1.0, 0.8, 0.1, 0.6) == pytest.approx(0.598)
    assert q_update(0.0, 0.0, 0.0, 0.1, 0.6) == 0.0
    assert q_update(0.2, 0.0, 0.5, 0.1, 0.6) == pytest.approx(0.2 + 0.1 * (0.3 - 0.2))


def test_q_update_small_table_sequence():
    # two states, chain 0 -> 1 -> goal; hand-computed three updates with alpha 0.1, gamma 0.6
    q = {("s0", "a"): 0.0, ("s1", "b"): 0.0}
    q[("s1", "b")] = q_update(q[("s1", "b")], 1.0, 0.0, 0.1, 0.6)  # 0.1
    q[("s0", "a")] = q_update(q[("s0", "a")], 0.0, q[("s1", "b")], 0.1, 0.6)  # 0.1 * 0.06 = 0.006
    q[("s1", "b")] = q_update(q[("s1", "b")], 1.0, 0.0, 0.1, 0.6)  # 0.1 + 0.1 * 0.9 = 0.19
    assert q[("s1", "b")] == pytest.approx(0.19)
    assert q[("s0", "a")] == pytest.approx(0.006)


def _selector(n: int, **kwargs) -> SubGoalSelector:
    sg = SubGoalSelector(SubGoalSelectorConfig(**kwargs))
    for _ in range(n):
        sg.add_goal()
    return sg


def test_subgoal_update_bootstraps_over_available_actions_only():
    sg = _selector(3)
    top = 2
    # in next state 0b001 goal 0 holds: its (large) value must be ignored by the max
    sg.row(top, 0b001)[:] = [9.0, 0.5, 0.2]
    sg.update(top, 0b000, 0, 1.0, 0b001)  # r = 0 (top not reached), next max = 0.5
    assert sg.row(top, 0b000)[0] == pytest.approx(0.1 * 0.6 * 0.5)
    assert sg.row(top, 0b000)[1:].tolist() == [0.0, 0.0]


def test_subgoal_update_terminal_no_bootstrap():
    sg = _selector(3)
    top = 2
    sg.row(top, 0b111)[:] = [5.0, 5.0, 5.0]
    sg.row(top, 0b110)[:] = [5.0, 5.0, 5.0]
    sg.update(top, 0b011, 2, 0.5, 0b111)  # top reached: r = 0.5, no bootstrap
    assert sg.row(top, 0b011)[2] == pytest.approx(0.05)
    # reaching the top goal while attempting another sub-goal also ends without bootstrap
    sg.update(top, 0b010, 0, 1.0, 0b110)
    assert sg.row(top, 0b010)[0] == pytest.approx(0.1)


def test_subgoal_update_failure_bootstraps_from_same_state():
    sg = _selector(2)
    sg.row(1, 0)[:] = [0.4, 0.2]
    sg.update(1, 0, 1, 0.0, 0)  # 0.2 + 0.1 (0 + 0.6 * 0.4 - 0.2) = 0.204
    assert sg.row(1, 0)[1] == pytest.approx(0.204)


def test_subgoal_rows_grow_with_new_goals():
    sg = _selector(2)
    sg.row(0, 0)[:] = [0.3, 0.7]
    sg.add_goal()
    assert sg.row(0, 0).tolist() == [0.3, 0.7, 0.0]


def test_subgoal_select_only_available():
    rng = np.random.default_rng(5)
    sg = _selector(3)
    sg.row(2, 0b011)[:] = [100.0, 100.0, 0.0]
    assert {sg.select(2, 0b011, 0.0, rng) for _ in range(100)} == {2}
    assert {sg.select(0, 0b110, 0.3, rng) for _ in range(100)} == {0}


def test_state_selector_prefers_deeper_states_with_depth_weight():
    ss = StateSelector(StateSelectorConfig(depth_weight=1.0))
    ss.add(0b111)  # three goals true: weight 4 against the all-false start's 1
    rng = np.random.default_rng(9)
    for _ in range(500):
        ss.select(rng)
    assert ss.n_chosen[1] > 2 * ss.n_chosen[0]  # with depth_weight 0 the two stay within 40 of each other


def test_failed_returns_push_a_state_away_until_it_is_reached_again():
    """failed_return_decay: two failed returns to 0b11 halve its weight twice; reaching it restores it."""
    ss = StateSelector(StateSelectorConfig(depth_weight=0.0, failed_return_decay=0.5))
    ss.add(0b11)
    ss.update(0b11, 0, returned=False)
    ss.update(0b11, 0, returned=False)
    ss.update(0, 0)  # a return that got there
    assert ss.n_failed == [0, 2]
    assert state_weights(ss.n_disc, ss.n_chosen, n_failed=ss.n_failed, decay=0.5).tolist() == [1.0, 0.25]
    ss.add(0b11)
    assert ss.n_failed == [0, 0]


def test_temperature_formula():
    assert temperature(0.0, 0.01, 0.6) == pytest.approx(0.6)
    assert temperature(1.0, 0.01, 0.6) == pytest.approx(0.01)
    assert temperature(0.5, 0.01, 0.6) == pytest.approx(0.305)
    sg = _selector(1, tau_max=0.6)  # SPEC §5.6's value (hgrail's default is 0.2, SPEC §5.9)
    assert sg.tau(0.0) == pytest.approx(0.6)
    assert sg.tau(1.0) == pytest.approx(0.01)
    assert sg.tau(0.5) == pytest.approx(0.305)


def test_fixed_and_flat_modes():
    fixed = _selector(3, mode="fixed", tau_fixed=0.2)
    assert fixed.tau(0.0) == 0.2 and fixed.tau(1.0) == 0.2
    flat = _selector(3, mode="flat")
    rng = np.random.default_rng(6)
    flat.row(1, 0)[:] = [100.0, 0.0, 100.0]
    assert {flat.select(1, 0, 0.0, rng) for _ in range(50)} == {1}


@pytest.mark.parametrize("kwargs", [{"alpha": 0.0}, {"gamma": 1.0}, {"mode": "x"}, {"tau_min": 0.0},
                                    {"tau_min": 0.7}, {"tau_fixed": 0.0}])
def test_subgoal_config_validation(kwargs):
    with pytest.raises(ValueError):
        SubGoalSelectorConfig(**kwargs)


def test_greedy_chain():
    sg = _selector(3)
    top = 2
    sg.row(top, 0b000)[:] = [0.5, 0.1, 0.2]
    sg.row(top, 0b001)[:] = [9.0, 0.1, 0.9]
    assert greedy_chain(sg, top) == [0, 2]
    # a tie goes to the top goal itself: an untrained table means "try it directly"
    fresh = _selector(3)
    assert greedy_chain(fresh, 2) == [2]
    assert greedy_chain(fresh, 0) == [0]
    fresh.row(2, 0b000)[:] = [0.3, 0.3, 0.0]  # a tie between two other goals: the lowest id
    assert greedy_chain(fresh, 2, max_len=1) == [0]


# --- State Selector --------------------------------------------------------------------------------
def test_state_weights_by_hand():
    assert state_weights([0, 3], [0, 3]).tolist() == [1.0, 2.0]
    np.testing.assert_allclose(state_weights([1, 0, 2], [3, 0, 8]), [1.0, 1.0, 1.0])
    np.testing.assert_allclose(state_weights([0], [1]), [1 / math.sqrt(2)])


def test_state_selector_archive_and_counts():
    ss = StateSelector(StateSelectorConfig(depth_weight=0.0))  # SPEC §5.8's weights
    assert ss.states == [0] and ss.n_disc == [0] and ss.n_chosen == [0]
    ss.add(0b01)
    ss.add(0b11)
    ss.add(0b01)  # archived once
    assert ss.states == [0, 0b01, 0b11]
    ss.update(0b11, 2)
    ss.update(0b11, 1)
    assert ss.n_disc == [0, 0, 3]
    rng = np.random.default_rng(7)
    picks = [ss.select(rng) for _ in range(600)]
    assert sum(ss.n_chosen) == 600
    assert ss.n_chosen == [picks.count(s) for s in ss.states]
    # choice rate ∝ (n_disc + 1) / sqrt(n): n grows as (n_disc + 1) ** (2/3), so n_2 ~ 4 ** (2/3) n_0 ~ 2.5 n_0
    for other in (0, 1):
        assert 2.0 < ss.n_chosen[2] / ss.n_chosen[other] < 3.2


def test_state_selector_count_bonus_balances():
    ss = StateSelector(StateSelectorConfig(depth_weight=0.0))  # SPEC §5.8's weights
    ss.add(1)
    rng = np.random.default_rng(8)
    for _ in range(400):
        ss.select(rng)
    # equal discoveries: the count bonus keeps the choices nearly balanced
    assert abs(ss.n_chosen[0] - ss.n_chosen[1]) < 40


# --- goal discovery --------------------------------------------------------------------------------
BG = 100
RED = (200, 0, 0)
BLUE = (0, 0, 220)


def blank(size: int = 16) -> np.ndarray:
    return np.full((size, size, 3), BG, dtype=np.uint8)


def with_square(frame: np.ndarray, r: int, c: int, k: int, colour) -> np.ndarray:
    out = frame.copy()
    out[r:r + k, c:c + k] = colour
    return out


def square_index(r: int, c: int, k: int, size: int = 16) -> np.ndarray:
    return np.array([i * size + j for i in range(r, r + k) for j in range(c, c + k)])


def noisy(frame: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    return np.clip(frame + rng.normal(0.0, sigma, frame.shape), 0, 255).astype(np.uint8)


def test_detect_square_exact_mask():
    before = blank()
    after = with_square(before, 4, 5, 3, RED)
    goal = detect(before, after, GoalDiscoveryConfig())
    assert goal is not None
    np.testing.assert_array_equal(goal.index, square_index(4, 5, 3))
    assert goal.pixels.dtype == np.int16
    assert goal.pixels.tolist() == [list(RED)] * 9
    mask = changed_mask(before, after, 40)
    assert mask.shape == (16, 16) and mask.sum() == 9 and mask[4:7, 5:8].all()


def test_detect_no_change():
    frame = with_square(blank(), 2, 2, 4, BLUE)
    assert detect(frame, frame.copy(), GoalDiscoveryConfig()) is None
    assert not changed_mask(frame, frame, 40).any()


def test_changed_mask_threshold_is_strict_and_symmetric():
    before = blank()
    at = before.copy()
    at[0, 0, 1] = BG + 40  # exactly the threshold: unchanged
    over = before.copy()
    over[0, 0, 2] = BG - 41  # one more, downwards: changed
    assert not changed_mask(before, at, 40).any()
    assert changed_mask(before, over, 40)[0, 0]
    assert changed_mask(over, before, 40)[0, 0]
    assert changed_mask(before, over, 40).sum() == 1


def test_detect_min_changed_fraction():
    cfg = GoalDiscoveryConfig()  # 0.002 * 4096 = 8.192 pixels at 64x64
    before = blank(64)
    eight = before.copy()
    eight.reshape(-1, 3)[:8] = RED
    nine = before.copy()
    nine.reshape(-1, 3)[:9] = RED
    assert detect(before, eight, cfg) is None
    goal = detect(before, nine, cfg)
    assert goal is not None and goal.index.tolist() == list(range(9))


def test_detect_ignores_camera_noise():
    rng = np.random.default_rng(9)
    clean = with_square(blank(), 8, 8, 4, BLUE)
    cfg = GoalDiscoveryConfig()
    for _ in range(50):
        assert detect(clean, noisy(clean, 5.0, rng), cfg) is None
        assert detect(noisy(clean, 5.0, rng), noisy(clean, 5.0, rng), cfg) is None


def test_detect_noise_plus_square():
    rng = np.random.default_rng(10)
    base = blank()
    square = set(square_index(3, 9, 4).tolist())
    near = {i * 16 + j for i in range(2, 8) for j in range(8, 14)}  # the square dilated by one pixel
    for _ in range(20):
        before = noisy(base, 5.0, rng)
        after = noisy(with_square(base, 3, 9, 4, RED), 5.0, rng)
        goal = detect(before, after, GoalDiscoveryConfig())
        assert goal is not None
        got = set(goal.index.tolist())
        assert square <= got
        assert got <= near


# --- goal matching ---------------------------------------------------------------------------------
def _goal(r: int, c: int, k: int, colour) -> GoalRepresentation:
    g = detect(blank(), with_square(blank(), r, c, k, colour), GoalDiscoveryConfig())
    assert g is not None
    return g


def test_is_achieved_and_mismatch():
    cfg = GoalMatchingConfig()
    a = _goal(2, 2, 3, RED)
    shows_a = with_square(blank(), 2, 2, 3, RED)
    assert mismatch(shows_a, a) == 0.0
    assert is_achieved(shows_a, a, cfg)
    # without A the mask shows background: |100-200| + |100-0| + |100-0| over 3 channels = 100
    assert mismatch(blank(), a) == pytest.approx(100.0)
    assert not is_achieved(blank(), a, cfg)
    # half of the square only: mean difference 100 * (5/9) > 20
    half = blank()
    half[2:3, 2:5] = RED
    half[3:4, 2:3] = RED
    assert mismatch(half, a) == pytest.approx(100.0 * 5 / 9)
    assert not is_achieved(half, a, cfg)


def test_is_achieved_with_noise():
    rng = np.random.default_rng(11)
    cfg = GoalMatchingConfig()
    a = _goal(2, 2, 3, RED)
    for _ in range(30):
        assert is_achieved(noisy(with_square(blank(), 2, 2, 3, RED), 5.0, rng), a, cfg)
        assert not is_achieved(noisy(blank(), 5.0, rng), a, cfg)


def test_flags_bitmask():
    cfg = GoalMatchingConfig()
    a, b = _goal(2, 2, 3, RED), _goal(10, 10, 4, BLUE)
    both = with_square(with_square(blank(), 2, 2, 3, RED), 10, 10, 4, BLUE)
    assert flags(blank(), [a, b], cfg) == 0
    assert flags(with_square(blank(), 2, 2, 3, RED), [a, b], cfg) == 0b01
    assert flags(with_square(blank(), 10, 10, 4, BLUE), [a, b], cfg) == 0b10
    assert flags(both, [a, b], cfg) == 0b11
    assert flags(both, [], cfg) == 0
    rng = np.random.default_rng(12)
    assert flags(noisy(both, 5.0, rng), [a, b], cfg) == 0b11


@pytest.mark.parametrize("sigma", [0.0, 5.0])
def test_same_goal(sigma):
    rng = np.random.default_rng(13)
    cfg, dcfg = GoalMatchingConfig(), GoalDiscoveryConfig()

    def cam(frame):
        return noisy(frame, sigma, rng) if sigma else frame

    a = _goal(2, 2, 3, RED)
    # A appears again (e.g. after a reset): the same goal
    before, after = cam(blank()), cam(with_square(blank(), 2, 2, 3, RED))
    again = detect(before, after, dcfg)
    assert again is not None
    assert same_goal(again, [a], after, cfg) == 0
    # the frame still shows A, and a change happens elsewhere: a new goal, not A
    shows_a = with_square(blank(), 2, 2, 3, RED)
    before, after = cam(shows_a), cam(with_square(shows_a, 10, 10, 4, BLUE))
    elsewhere = detect(before, after, dcfg)
    assert elsewhere is not None
    assert is_achieved(after, a, cfg)
    assert same_goal(elsewhere, [a], after, cfg) is None
    # the same place changes to another colour: A's mask, but A is not what the frame shows
    before, recoloured_frame = cam(blank()), cam(with_square(blank(), 2, 2, 3, BLUE))
    recoloured = detect(before, recoloured_frame, dcfg)
    assert recoloured is not None
    assert same_goal(recoloured, [a], recoloured_frame, cfg) is None
    # with two stored goals, the matching one is found
    b = _goal(10, 10, 4, BLUE)
    assert same_goal(elsewhere, [a, b], after, cfg) == 1


# --- experts ---------------------------------------------------------------------------------------
def test_world_model_learns_linear_system():
    rng = np.random.default_rng(14)
    n_obs, n_act = 4, 3
    a_matrix = rng.normal(0.0, 0.5, (n_obs, n_act))
    wm = WorldModel(n_obs, n_act, ridge=1e-3, refit=64)
    x0 = rng.normal(size=n_obs)
    acts = candidate_actions(5, -np.ones(n_act), np.ones(n_act), rng)
    np.testing.assert_array_equal(wm.predict(x0, acts), np.tile(x0, (5, 1)))  # before a fit: no change
    for _ in range(320):  # 5 refits
        x, a = rng.normal(size=n_obs), rng.uniform(-1.0, 1.0, n_act)
        wm.learn(x, a, x + a_matrix @ a)
    for _ in range(10):
        x = rng.normal(size=n_obs)
        actions = rng.uniform(-1.0, 1.0, (7, n_act))
        np.testing.assert_allclose(wm.predict(x, actions), x + actions @ a_matrix.T, atol=1e-3)


def test_world_model_interactions_learn_a_state_dependent_effect():
    """A held object reads 0 and stops moving with the arm: the effect of an action depends on a bit of
    the perception. The product features learn it exactly; a linear model cannot."""
    rng = np.random.default_rng(19)
    models = {flag: WorldModel(2, 1, ridge=1e-6, refit=32, interactions=flag) for flag in (False, True)}

    def step(x, a):  # slot 0 moves with -a unless bit 1 (held) is set
        return np.array([x[0] - a[0] * (1.0 - x[1]), x[1]])

    for _ in range(320):
        x, a = np.array([rng.normal(), float(rng.integers(0, 2))]), rng.uniform(-1, 1, 1)
        for wm in models.values():
            wm.learn(x, a, step(x, a))
    actions = np.array([[-1.0], [0.5]])
    for held in (0.0, 1.0):
        x = np.array([0.3, held])
        want = np.array([step(x, a) for a in actions])
        np.testing.assert_allclose(models[True].predict(x, actions), want, atol=1e-4)
        assert np.abs(models[False].predict(x, actions) - want).max() > 0.2


def test_world_model_refits_only_every_refit_transitions():
    rng = np.random.default_rng(15)
    wm = WorldModel(2, 1, ridge=1e-3, refit=10)
    for _ in range(9):
        x, a = rng.normal(size=2), rng.uniform(-1, 1, 1)
        wm.learn(x, a, x + np.array([2.0, -1.0]) * a[0])
    assert not wm.weights.any()
    x, a = rng.normal(size=2), rng.uniform(-1, 1, 1)
    wm.learn(x, a, x + np.array([2.0, -1.0]) * a[0])
    assert wm.weights.any()


def test_utility_model_separates_clusters():
    rng = np.random.default_rng(16)
    u = UtilityModel(2, ExpertConfig(), rng)
    assert not u.trained
    assert u(np.ones((3, 2))).tolist() == [0.0, 0.0, 0.0]
    neg = rng.normal(-1.0, 0.2, (200, 2))
    pos = rng.normal(1.0, 0.2, (200, 2))
    u.add(neg, np.zeros(200))
    assert u.train(rng) == 0.0 and not u.trained  # no positive label yet: U stays 0
    u.add(pos, np.ones(200))
    for _ in range(40):
        u.train(rng)
    assert u.trained
    test_neg = rng.normal(-1.0, 0.2, (50, 2))
    test_pos = rng.normal(1.0, 0.2, (50, 2))
    assert u(test_pos).min() > 0.8
    assert u(test_neg).max() < 0.2
    assert np.all((u(rng.normal(0, 3, (100, 2))) >= 0) & (u(rng.normal(0, 3, (100, 2))) <= 1))


def test_utility_model_is_the_float64_mlp_and_its_step_the_bce_gradient_step():
    """U_g acts as the float64 MLP; its SGD step (hidden tanh in float32, for speed) is the exact BCE
    gradient step of that network within float32's rounding."""
    rng = np.random.default_rng(18)
    cfg = ExpertConfig(hidden=16)
    u = UtilityModel(5, cfg, rng)
    u.trained = True
    x, y = rng.normal(size=(32, 5)), rng.random(32)

    def forward(w1, b1, w2, b2):
        return 1.0 / (1.0 + np.exp(-(np.tanh(x @ w1 + b1) @ w2 + b2)))

    before = (u.w1.copy(), u.b1.copy(), u.w2.copy(), u.b2)
    np.testing.assert_allclose(u(x), forward(*before), rtol=0, atol=1e-12)
    assert u(x).dtype == np.float64
    p = forward(*before)
    h = np.tanh(x @ before[0] + before[1])
    g = (p - y) / len(y)
    lr = cfg.learning_rate
    u._sgd_step(x.copy(), y)
    np.testing.assert_allclose(u.w2, before[2] - lr * h.T @ g, rtol=0, atol=1e-8)
    np.testing.assert_allclose(u.b2, before[3] - lr * g.sum(), rtol=0, atol=1e-8)
    np.testing.assert_allclose(u.w1, before[0] - lr * x.T @ ((g[:, None] * before[2]) * (1 - h * h)),
                               rtol=0, atol=1e-8)


def test_utility_step_reorderings_keep_the_bits():
    """The fewer numpy calls of U_g's hot path change no bit: ``-b - z`` is ``-(z + b)`` (round to nearest
    is symmetric), and a power-of-two learning rate may scale before or after a product."""
    rng = np.random.default_rng(19)
    z, b = rng.normal(0.0, 5.0, 10_000), float(rng.normal())
    assert np.array_equal(_sigmoid_of_sum(z.copy(), b), 1.0 / (1.0 + np.exp(-(z + b))))
    h, g = np.tanh(rng.normal(size=(32, 64))), rng.normal(size=32) / 32
    assert np.array_equal((0.5 * h.T) @ g, 0.5 * (h.T @ g))


def test_utility_buffer_is_a_ring():
    cfg = ExpertConfig(buffer_size=32)
    u = UtilityModel(1, cfg, np.random.default_rng(17))
    u.add(np.arange(40.0)[:, None], np.arange(40.0) / 40)
    assert u._x[:, 0].tolist() == [float(v) for v in list(range(32, 40)) + list(range(8, 32))]


def test_novelty_by_hand():
    predicted = np.array([[0.0, 0.0], [1.0, 0.0]])
    visited = np.array([[3.0, 4.0], [0.0, 0.0]])
    # distances: (5, 0) and (sqrt 20, 1); novelty = mean of distance ** 0.5
    expected = [(math.sqrt(5.0) + 0.0) / 2, (20.0 ** 0.25 + 1.0) / 2]
    np.testing.assert_allclose(novelty(predicted, visited), expected, rtol=1e-9, atol=1e-7)
    assert novelty(np.zeros((1, 3)), np.zeros((4, 3))).tolist() == [0.0]


def test_novelty_of_the_nearest_neighbours_by_hand():
    predicted = np.array([[0.0, 0.0]])
    visited = np.array([[3.0, 4.0], [0.0, 1.0], [0.0, 16.0]])  # distances 5, 1, 16
    np.testing.assert_allclose(novelty(predicted, visited, neighbours=2), [(1.0 + math.sqrt(5.0)) / 2], rtol=1e-9)
    assert novelty(predicted, visited, neighbours=3).tolist() == novelty(predicted, visited).tolist()
    assert novelty(predicted, visited, neighbours=9).tolist() == novelty(predicted, visited).tolist()


def test_trial_memory_keeps_the_last_states_bit_for_bit():
    rng = np.random.default_rng(19)
    states, predicted = rng.normal(size=(12, 5)), rng.normal(size=(30, 5))
    memory = TrialMemory(8, 5)
    for n, x in enumerate(states, start=1):
        memory.add(x)
        expected = novelty(predicted, states[max(0, n - 8):n])
        if n <= 8:  # rows in order: exactly the plain function's bits
            assert memory.novelty(predicted).tobytes() == expected.tobytes()
        else:  # wrapped: the ring's row order differs, the value does not
            np.testing.assert_allclose(memory.novelty(predicted), expected, rtol=1e-12)


def test_candidate_actions_shapes_and_bounds():
    rng = np.random.default_rng(18)
    three = candidate_actions(200, -np.ones(3), np.ones(3), rng)
    assert three.shape == (200, 3)
    speed = np.linalg.norm(three, axis=1)  # a direction and a speed in (0, 1] (SPEC §5.7)
    assert speed.min() > 0 and speed.max() <= 1 + 1e-12
    assert speed.min() < 0.1 and speed.max() > 0.9
    one = candidate_actions(500, np.array([-1.0]), np.array([1.0]), rng)
    assert one.shape == (500, 1)
    assert one.min() >= -1.0 and one.max() <= 1.0
    assert one.min() < -0.9 and one.max() > 0.9  # spread over the whole box
    wide = candidate_actions(500, np.array([-90.0]), np.array([90.0]), rng)
    assert wide.min() >= -90.0 and wide.max() <= 90.0 and wide.max() > 80.0


# --- agent edge case -------------------------------------------------------------------------------

def test_epoch_whose_top_goal_holds_at_reset():
    from hgrail.agent.agent import HGrailAgent
    from hgrail.config import system_config
    from hgrail.envs import make_env
    from hgrail.experiment.ground_truth import GroundTruthRecorder
    from hgrail.seeding import make_rngs

    env = GroundTruthRecorder(make_env("rldm2025-tabletop"))
    rngs = make_rngs(0)
    agent = HGrailAgent(system_config("hgrail"), env.observation_space, env.action_space, rngs)
    frame = env.reset(seed=rngs.env)[0]["image"]
    index = np.arange(20)  # a goal whose pixels are what every reset shows (the table corner)
    agent._frame, agent.epoch = frame, 0
    agent._add_goal(GoalRepresentation(index, frame.reshape(-1, 3)[index].astype(np.int16)))
    record = agent.run_epoch(env, 1, top=0)
    assert record.success
