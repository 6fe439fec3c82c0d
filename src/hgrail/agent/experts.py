"""Experts (SPEC §5.7): one deliberative skill per goal, as in the authors' MDB/MotivEn lineage.

A shared **world model** predicts the next perception for a candidate action; each goal's **utility
model** U_g (a small MLP, perception -> [0, 1]) scores predicted perceptions by how likely they lead to
g. At each step the expert samples ``n_candidates`` actions and takes the best; it is *in control*
when the best U_g reaches ``certainty_threshold``, otherwise it explores by novelty (the candidate whose
predicted perception is farthest from the trial's states, mean distance^0.5; in a discovery epoch's
exploration trials, from the ``novelty_neighbours`` nearest of them). An anti-trace (in control
for more than 2 steps and U_g of the perception reached did not increase) ends the trial as a failure
(SPEC §5.7), or, while learning, hands its rest to novelty search (``explore_after_anti_trace``).
U_g is trusted only once it holds ``min_traces`` success traces (the authors scale a map's certainty by
0.05 while it holds <= 3 traces, which keeps it below the 0.1 threshold).

The world model is in :mod:`.world_model`; the candidate actions, novelty search and the Brownian walk
of frozen tests are in :mod:`.exploration`. All maths is plain numpy: tiny MLPs are 4-7x faster per call
in numpy than in torch on this machine.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["ExpertConfig", "UtilityModel", "AntiTrace", "mirror_images"]

Array = NDArray[np.float64]


AUTHORS_TRACE_LENGTH = 15  #: the authors' short-term trace buffer, the last 15 perceptions (SPEC §5.7)


@dataclass(frozen=True)
class ExpertConfig:
    """Experts, utility models and the world model."""

    n_candidates: int = 20
    """Candidate actions evaluated per step."""
    certainty_threshold: float = 0.1
    """Smallest best U_g for the expert to be in control."""
    min_traces: int = 4
    """Success traces U_g must hold before the expert may take control (authors: certainty x 0.05 while <= 3)."""
    trace_length: int = 0
    """Steps before a success that get a label, 1 - k / trace_length: U_g is blind beyond it, so it bounds
    how far from its goal an expert takes control. SPEC §5.9 (15 in hgrail-authors, the authors' on every
    env): 0, the env's ``label_horizon`` where it declares one (the ICDL-2022 plane: 30, as its starts
    lie up to 45 moves from a ball), else the authors' 15 (:func:`hgrail.envs.label_horizon`)."""
    label_by_path: bool = True
    """SPEC §5.9 (off in hgrail-authors): k in the label 1 - k / trace_length counts the path to the
    success in full-speed moves (the sum of the speeds), not the steps, so slow moves next to the goal
    do not spread low labels over the place where the goal is one short move away."""
    label_success_state: bool = True
    """SPEC §5.9 (off in hgrail-authors): the post-success perception also gets label 1."""
    label_last_move: bool = False
    """SPEC §5.9 candidate (measured, not adopted): k in the label 1 - k / trace_length also counts the
    move that made the goal happen, so the last state before the success gets 1 - |that move| /
    trace_length, below the post-success and predicted-success perceptions (label 1). A button is pressed
    on the move that enters its press radius, so the last state before every press lies just outside it;
    labelled 1, like the perceptions inside, these make a ring of U_g's maximum just outside the radius,
    where the expert hovers until an anti-trace (dev-100, seed 17, G6 at epoch 950: U_g 0.93 six cm off
    the button, 0.89 over it; off: the last state before the success is labelled 1, as in the authors'
    code)."""
    label_predicted_success: bool = True
    """SPEC §5.9 (off in hgrail-authors): the world model's prediction of the successful move's outcome also
    gets label 1. The expert scores candidates by U_g of *predicted* perceptions, which hardly show the
    goal's own effect (the post-success perception does), so without it U_g may peak centimetres from
    where the goal happens."""
    mirror_traces: bool = False
    """SPEC §5.9 candidate: the states of a success trace before the success are also stored reflected
    through the success point (the world model's prediction of the successful move with
    ``label_predicted_success``, else the last state before it), each image with its state's label. The
    traces of a goal come from the sides its first approaches took, and an MLP fitted to them keeps
    rising past the goal, where nothing is labelled: the expert overshoots to the workspace's edge
    (dev-622's place goal). A move of the end effector shifts every object-relative component alike and
    a trace holds no flag change, so an image is the perception of the move as far the other way. Only
    where the env has object slots (``perception_slots``: positions relative to the end effector); the
    plane perceives distances, whose images are no perception (off: the trace alone)."""
    novelty_memory: int = 200
    """States of the trial kept for novelty search."""
    novelty_neighbours: int = 5
    """SPEC §5.9 (0 in hgrail-authors): the exploration trials of a discovery epoch (no sub-goal) score a
    candidate by the mean distance^0.5 to the ``novelty_neighbours`` nearest states of the trial, the
    sparseness of Lehman & Stanley's novelty search (2011), not to all of them: the point farthest from
    all a trial visited lies on a wall of the workspace, where three quarters of their steps went.
    Exploration within a sub-goal's trial (before the trace gate, after an anti-trace) keeps the mean
    over all (SPEC §5.7; 0: all, in every trial)."""
    novelty_in_seen_range: bool = False
    """SPEC §5.9 candidate: novelty search scores each candidate's predicted perception clipped, component
    by component, to the range of the perceptions seen so far, so a push against a wall of the workspace,
    which the learned world model extrapolates past the wall, no longer looks novel (off: SPEC §5.7, the
    raw prediction)."""
    novelty_across_trials: bool = False
    """SPEC §5.9 candidate: the exploration trials of a discovery epoch share one novelty memory (still
    ``novelty_memory`` states), so each goes where the ones before it did not (off: SPEC §5.7, each trial
    forgets the states of the last; every exploration trial then starts its search from scratch)."""
    anti_trace_steps: int = 2
    """Steps in control after which a non-increasing U_g ends the trial."""
    anti_trace_patience: int = 3
    """SPEC §5.9: consecutive non-increasing steps that make an anti-trace (1: the first one, SPEC §5.7)."""
    explore_after_anti_trace: bool = True
    """SPEC §5.9 (off in hgrail-authors): while learning, an anti-trace hands the rest of the trial to novelty
    exploration from where the expert stalled, instead of ending it (SPEC §5.7). The stall is labelled 0
    unless the goal is reached after it (a 0.5 attempt); frozen tests still end at the anti-trace (unless
    ``frozen_explore_after_anti_trace``). An expert stalls a few centimetres from its goal, and the trial
    that ends there sends the arm to a random start."""
    frozen_explore_after_anti_trace: bool = False
    """SPEC §5.9 candidate (measured, not adopted): with ``explore_after_anti_trace``, frozen tests too hand
    the rest of a trial to (Brownian) exploration after an anti-trace, so a test measures the policy
    training measures: an expert that stalls at a false peak of U_g, where training succeeds by exploring
    on, fails every test."""
    explored_stall_negatives: bool = False
    """SPEC §5.9 candidate (measured, not adopted): with ``explore_after_anti_trace``, the stall is labelled
    0 also when the goal is reached by exploring on from it, unless it lies within the success trace (its
    last ``trace_length`` states), whose labels then cover it (off: a stall the goal is reached after is
    never labelled). An expert that stalls at a false peak of U_g in every frozen test can still succeed in
    training, where exploration finishes the job, and its U_g never learns that the peak leads nowhere."""
    other_goal_negatives: bool = False
    """SPEC §5.9 candidate (measured, not adopted): when the expert, in control, makes another goal true
    instead of its own (it presses the neighbouring button), the perception it made that move from is
    labelled 0 for its U_g, under the same rule as an anti-trace's (0: such a trial only ends, SPEC §5.7).
    The labels 1 - k / 15 leave U_g nearly as high at a neighbour 10 cm away as next to the goal."""
    other_goal_dead_ends: bool = False
    """SPEC §5.9 candidate (measured, not adopted: slower on icdl2022's G6): ``other_goal_negatives`` only
    where the goal has never been reached from the flag state the other goal left (a cylinder put in the
    wrong box, which the goal cannot come back from), not after a move the goal has been reached after
    before (a neighbouring button pressed on the way)."""
    other_goal_unrecovered: bool = False
    """SPEC §5.9 candidate (measured, not adopted: slower recovery on the tabletop and icdl2022):
    ``other_goal_negatives`` only when the sub-goal is not reached again later in the same epoch: the
    negative waits for the epoch's end, so a neighbouring button pressed on the way (the goal is reached at
    the next trial) is not labelled, and a cylinder put in the wrong box (never) is."""
    anti_trace_negatives: bool = True
    """Store the perception reached at an anti-trace with label 0 (SPEC §5.7); off: the anti-trace only
    ends the trial (SPEC §5.9 candidate)."""
    anti_trace_min_gain: float = 0.0
    """SPEC §5.9: a step raising U_g by no more than this counts as not increasing (0: SPEC §5.7), so an
    expert hovering on a plateau of U_g next to the goal is stopped and the plateau labelled 0."""
    hidden: int = 64
    """Hidden units of the utility MLP (SPEC §5.9: 64, a sharper peak at the goal; hgrail-authors: 32)."""
    learning_rate: float = 0.5
    """SGD step of the utility MLP."""
    input_gain: float = 1.0
    """SPEC §5.9 candidate (measured, not adopted: fewer pairs on every development scenario at 3): U_g
    reads its perception times this factor (1: as given, SPEC §5.7). Positions are in workspace units,
    where buttons 10 cm apart differ by about 0.15, and U_g forms a plateau around a button; a gain lets
    the first layer resolve such distances sooner from its random start."""
    train_batches: int = 48
    """Minibatches of 32 per training call (SPEC §5.9: 48, enough to fit each new trace; hgrail-authors: 16)."""
    buffer_size: int = 4000
    """Labelled perceptions kept per goal."""
    recent_share: float = 0.0
    """SPEC §5.9 candidate: once the agent has seen the scene change (the frame at a full reset differs
    from the last one's), this share of each training minibatch is drawn from the perceptions stored
    since, so the new context is not outweighed by thousands of perceptions from a world that is gone
    (0, and before any change: uniform over the buffer, SPEC §5.7)."""
    relabel_radius: float = 0.1
    """SPEC §5.9 (0 in hgrail-authors): a stored negative lying within this distance (in perception
    units) of a state of a new success trace is given that state's label instead, since the goal was
    reached from there after all (0: negatives are never revised, SPEC §5.7)."""
    negative_memory: int = 0
    """SPEC §5.9 candidate (measured, not adopted): anti-trace negatives kept per goal in a ring of this
    size, apart from the buffer, so they cannot pile up next to a goal its expert stalls beside; 0 keeps
    them in the shared buffer (SPEC §5.7)."""
    slot_dropout: float = 0.0
    """SPEC §5.9 candidate: in each training minibatch, each object's slot of each perception (its relative
    coordinates and presence bit, given by the env's ``perception_slots``) reads "absent" (the sentinel 0)
    with this probability, so U_g does not rest on objects its goal does not need and keeps its shape
    when one of them vanishes in a change (0: the perceptions as stored, SPEC §5.7)."""
    world_model_ridge: float = 1e-3
    """Ridge term of the linear world model."""
    world_model_refit: int = 64
    """Transitions between refits of the world model."""
    world_model_interactions: bool = True
    """SPEC §5.9 (off in hgrail-authors): action x perception product features in the world model."""
    lookahead: bool = False
    """SPEC §5.9 candidate (measured, not adopted): when no candidate is predicted to raise U_g, score
    each candidate by the best two-step continuation through the world model (a move that crosses a
    dip of U_g next to the goal), where the model predicts from any state (the learned one)."""
    unseen_inputs_silent: bool = False
    """SPEC §5.9 candidate (measured, not adopted): a perception component that has never varied in U_g's data
    (an object not yet in the scene, a light never seen lit) gets zero weight until it does, so an
    object appearing after a change does not move U_g through weights that were never trained."""

    def __post_init__(self) -> None:
        if self.n_candidates < 1 or not 0 < self.certainty_threshold < 1 or self.trace_length < 0 \
                or self.anti_trace_patience < 1 or self.min_traces < 1:
            raise ValueError("experts: n_candidates >= 1, certainty_threshold in (0, 1), trace_length >= 0, "
                             "anti_trace_patience >= 1, min_traces >= 1")
        if self.hidden < 1 or self.learning_rate <= 0 or self.buffer_size < 32 or self.world_model_refit < 1 \
                or self.negative_memory < 0 or not 0 <= self.slot_dropout < 1 or not 0 <= self.recent_share <= 1 \
                or self.input_gain <= 0 or self.novelty_neighbours < 0:
            raise ValueError("experts: hidden >= 1, learning_rate > 0, buffer_size >= 32, world_model_refit >= 1, "
                             "negative_memory >= 0, slot_dropout in [0, 1), recent_share in [0, 1], input_gain > 0, "
                             "novelty_neighbours >= 0")


class AntiTrace:
    """Watches an expert in control: an anti-trace is ``patience`` consecutive steps, after the first
    ``steps`` in control, on which U_g of the perception actually reached did not grow by more than
    ``min_gain`` (SPEC §5.7: judged on what happened, not on the world model's prediction).

    Utilities come as callables and are computed only when a later comparison needs them.
    """

    def __init__(self, steps: int, patience: int, min_gain: float) -> None:
        self.steps, self.patience, self.min_gain = steps, patience, min_gain
        self.control_steps, self.stalled, self.u_prev = 0, 0, -np.inf

    def take_control(self, u: Callable[[], float]) -> None:
        """The expert takes control at a perception of utility ``u()``."""
        if self.steps == 0:  # compared at the very next step
            self.u_prev = u()

    def update(self, in_control: bool, u_now: Callable[[], float]) -> bool:
        """After a step: whether it completes an anti-trace (``u_now()``: U_g of the perception reached)."""
        if not in_control:
            self.control_steps = self.stalled = 0
            return False
        self.control_steps += 1
        if self.control_steps < self.steps:
            return False  # neither compared now nor at the next step
        u = u_now()
        stalled = self.control_steps > self.steps and u <= self.u_prev + self.min_gain
        self.stalled = self.stalled + 1 if stalled else 0
        self.u_prev = u
        return self.stalled >= self.patience


def mirror_images(states: Array, centre: Array) -> Array:
    """Each state reflected through ``centre``, ``2 c - x`` (``mirror_traces``): the perception of the move
    that goes as far past the success point as the state lies before it.

    Examples
    --------
    >>> mirror_images(np.array([[0.0, 1.0], [1.0, 1.0]]), np.array([2.0, 1.0])).tolist()
    [[4.0, 1.0], [3.0, 1.0]]
    """
    return 2.0 * centre - states


def _tanh32_in_place(h: Array) -> Array:
    """tanh(h), overwriting ``h``, computed in float32, for the SGD step only. numpy's float64 tanh takes
    about 14 ns per element on an AVX2 core against 2.5 ns in float32, and tanh was a sixth of a run,
    most of it in training; the step then moves the weights by float32's error (< 1e-7) times the
    learning rate, which decisions almost never resolve. Acting keeps float64: U_g ranks candidates whose
    values may differ by less than 1e-7, and float32 there reranked about 20 of 159,000 candidate sets in
    an ``icdl2022`` run, which made every run a new draw (docs/results/dev/README.md, "The nineteenth")."""
    return np.tanh(h, out=h, dtype=np.float32, casting="unsafe")


def _sigmoid_of_sum(z: Array, b: float) -> Array:
    """1 / (1 + exp(-(z + b))), overwriting ``z``: U_g is evaluated at every step and trained 200,000
    times a run, on arrays so small that each numpy call costs more than its arithmetic. ``-b - z`` is
    ``-(z + b)`` to the bit (IEEE rounding is symmetric), in one call instead of two."""
    np.exp(np.subtract(-b, z, out=z), out=z)
    z += 1.0
    return np.divide(1.0, z, out=z)


class UtilityModel:
    """U_g: perception -> probability of reaching goal g; a one-hidden-layer MLP trained by SGD."""

    def __init__(self, n_obs: int, config: ExpertConfig, rng: np.random.Generator,
                 slots: Array | None = None) -> None:
        self.config = config
        self.slots = slots if config.slot_dropout > 0 else None  #: object slots (rows) for slot_dropout
        self.w1 = rng.normal(0.0, 1.0 / np.sqrt(n_obs), (n_obs, config.hidden))
        self.b1 = np.zeros(config.hidden)
        self.w2 = rng.normal(0.0, 1.0 / np.sqrt(config.hidden), config.hidden)
        self.b2 = -2.0  # start pessimistic: U ~ 0.12, below certainty for most states after the first data
        self._x = np.zeros((config.buffer_size, n_obs))
        self._y = np.zeros(config.buffer_size)
        self._n = 0
        self._negatives = np.zeros((config.negative_memory, n_obs))  # label 0, with negative_memory
        self._n_negatives = 0
        self._lo, self._hi = np.full(n_obs, np.inf), np.full(n_obs, -np.inf)  # range seen per component
        self._active: Array | None = None  # components that varied (unseen_inputs_silent), from the first fit
        self.trained = False
        self.n_traces = 0  #: success traces stored
        self._since_change: int | None = None  # perceptions stored when the scene last changed

    @property
    def trusted(self) -> bool:
        """Whether U_g holds enough success traces to take control (``min_traces``)."""
        return self.n_traces >= self.config.min_traces

    def __call__(self, x: Array) -> Array:
        """U_g for each row of ``x``."""
        if not self.trained:
            return np.zeros(len(x))
        h = x @ self.w1
        if self.config.input_gain != 1.0:
            h *= self.config.input_gain
        h += self.b1
        return _sigmoid_of_sum(np.tanh(h, out=h) @ self.w2, self.b2)

    def add_trace(self, states: Array, labels: Array) -> None:
        """Store the states of a success trace with their decaying labels."""
        if self.config.relabel_radius > 0:
            self._relabel_contradicted(states, labels)
        self.add(states, labels)
        self.n_traces += 1

    def _relabel_contradicted(self, states: Array, labels: Array) -> None:
        """Negatives next to a success trace's states take the label of the nearest one."""
        size = min(self._n, self.config.buffer_size)
        zeros = np.flatnonzero(self._y[:size] == 0.0)
        if not zeros.size:
            return
        d2 = ((self._x[zeros, None, :] - states[None]) ** 2).sum(axis=2)
        nearest = d2.argmin(axis=1)
        close = d2[np.arange(len(zeros)), nearest] <= self.config.relabel_radius ** 2
        self._y[zeros[close]] = labels[nearest[close]]

    def scene_changed(self) -> None:
        """The agent saw the scene change: ``recent_share`` now draws from what is stored from here on."""
        self._since_change = self._n

    def add_negative(self, x: Array) -> None:
        """Store an anti-trace perception with label 0 (in its own ring with ``negative_memory``)."""
        if not self.config.negative_memory:
            self.add(x[None], np.zeros(1))
            return
        self._see(x[None])
        self._negatives[self._n_negatives % len(self._negatives)] = x
        self._n_negatives += 1

    def _see(self, states: Array) -> None:
        np.minimum(self._lo, states.min(axis=0), out=self._lo)
        np.maximum(self._hi, states.max(axis=0), out=self._hi)

    def add(self, states: Array, labels: Array) -> None:
        """Store labelled perceptions (a ring buffer)."""
        self._see(states)
        for x, y in zip(states, labels):
            i = self._n % self.config.buffer_size
            self._x[i], self._y[i] = x, y
            self._n += 1

    def train(self, rng: np.random.Generator) -> float:
        """A few SGD minibatches of binary cross-entropy on soft labels; returns the last loss."""
        size = min(self._n, self.config.buffer_size)
        if size == 0 or not self._y[:size].any():
            return 0.0  # nothing positive yet: U stays 0 and the expert explores
        self.trained = True
        if self.config.unseen_inputs_silent:
            self._silence_unseen()
        negatives = min(self._n_negatives, len(self._negatives))
        since = 0 if self._since_change is None else min(self._n - self._since_change, size)
        batch = min(32, size + negatives)
        recent = round(self.config.recent_share * batch) if since else 0
        for idx in self._batch_indices(rng, size + negatives, batch, since, recent):
            rows = np.minimum(idx, size - 1) if negatives else idx
            x, y = self._x.take(rows, 0), self._y.take(rows)  # take: fancy indexing at a third of the cost
            if negatives:  # indices past the buffer draw from the negatives' ring
                past = idx >= size
                x[past], y[past] = self._negatives[idx[past] - size], 0.0
            if self.slots is not None:
                self._drop_slots(x, rng)
            p = self._sgd_step(x, y)
        eps = 1e-9  # the loss of the last minibatch, before its step
        return float(-(y * np.log(p + eps) + (1 - y) * np.log(1 - p + eps)).mean())

    def _batch_indices(self, rng: np.random.Generator, n: int, batch: int, since: int,
                       recent: int) -> Iterator[Array]:
        """The sample indices (of ``n``) of each training minibatch, drawn when the minibatch is due."""
        if not recent and self.slots is None:
            # Nothing else draws between the minibatches: one call gives the same numbers as one call per
            # minibatch (the generator's stream does not depend on how it is split), at a fraction of the cost.
            yield from rng.integers(0, n, (self.config.train_batches, batch))
            return
        for _ in range(self.config.train_batches):
            idx = rng.integers(0, n, batch)
            if recent:  # stored since the change, counted back from the newest
                idx[:recent] = (self._n - 1 - rng.integers(0, since, recent)) % self.config.buffer_size
            yield idx

    def _drop_slots(self, x: Array, rng: np.random.Generator) -> None:
        """Make each object of each row of ``x`` (a copy) absent with probability ``slot_dropout``."""
        assert self.slots is not None
        dropped = (rng.random((len(x), len(self.slots))) < self.config.slot_dropout).astype(np.float64)
        x *= (dropped @ self.slots) == 0

    def _silence_unseen(self) -> None:
        """Zero the input weights of the components that have not varied yet. At the first fit the
        others keep their random start; a component that starts to vary later starts from zero, so
        U_g is continuous when it wakes (and the random start breaks the hidden units' symmetry)."""
        varied = (self._hi > self._lo).astype(np.float64)
        if self._active is None:
            self.w1 *= varied[:, None]
        self._active = varied

    def _sgd_step(self, x: Array, y: Array) -> Array:
        """One SGD step; returns the predictions it was computed from."""
        gain = self.config.input_gain
        h = x @ self.w1
        if gain != 1.0:  # as in __call__: no extra pass over the batch while the candidate is off
            h *= gain
        h += self.b1
        _tanh32_in_place(h)  # in place, as the arrays below
        p = _sigmoid_of_sum(h @ self.w2, self.b2)
        g = p - y
        g /= len(y)  # d(BCE)/dz for a sigmoid output
        gh = g[:, None] * self.w2  # the outer product g w2^T
        slope = h * h
        np.subtract(1.0, slope, out=slope)
        gh *= slope
        # np.add.reduce is ndarray.sum without its Python wrapper. lr * (h^T g) has the bits of
        # (lr h^T) g when lr is a power of two (the default 0.5), with one pass over h fewer.
        lr = self.config.learning_rate
        self.w2 -= lr * (h.T @ g)
        self.b2 -= lr * float(np.add.reduce(g))
        step = x.T @ gh
        if gain != 1.0:
            step *= gain
        if self._active is not None:
            step *= self._active[:, None]  # silent components stay at zero weight
        step *= lr
        self.w1 -= step
        self.b1 -= lr * np.add.reduce(gh, 0)
        return p
