"""The track manager: combines the initiator and an updater into the AUV track, and decides
what is published (Stone Soup's tracker role; robot_localization's defensive habits).

Per FOA (`FoaTracker.add_foa`):
- input checks (non-finite, negative variance, implausible Doppler), duplicates, a clock that
  went back (reset), and a rate limit: an FOA closer in time than `min_foa_spacing` ping
  intervals to one already held is dropped and counted, so a burst of bogus FOAs costs
  bounded CPU and cannot flood the track;
- before a track exists: collect a batch and ask the initiator, from `window_size` FOAs on,
  every `init_retry_every` FOAs until it finds a hypothesis, which is published at once;
- with a track: every hypothesis (mode) is predicted, updated with the depth reports and the
  FOA, and re-weighted by the FOA's likelihood. While the track is still initialising the
  batch fit is redone on the growing batch (up to `init_max_measurements`), which handles the
  nonlinearity better than the filter's recursion; it hands over to the filter only a fit
  whose chi-square is quadratic around it (its Gaussian describes it). Modes are pruned when far behind; the
  ambiguity is resolved when the dominant mode leads by `resolve_log_ratio`, and the runner-up
  is still tested for `runner_up_probation` FOAs (a later reversal stays possible);
- gating with widening and re-initialisation after runs of rejections; a consistency monitor
  (summed NIS of the last `consistency_window` accepted FOAs against its chi-square band) that
  degrades the status and, if it persists, re-initialises from the recent FOAs; a gap of
  `lost_missed_pings` measured ping intervals re-initialises too, and so does an estimated
  speed above `search_max_speed` (a track running away, caught before the NIS monitor);
- at the end of the batch phase the IMM's models start from the batch fit, each with its own
  motion's process noise over the batch (a manoeuvre model's covariance says the AUV may have
  manoeuvred while the batch was collected), and the estimates published while initialising
  carry that mixture's covariance;
- output checks: an estimate whose horizontal std exceeds `max_position_std`, or that jumps
  more than `max_jump` beyond what `search_max_speed` allows, is never published as a
  position: the status becomes LOST and the estimate carries the last good one (or none).
The ping interval is measured from the stamps (median spacing), never assumed.
"""

from __future__ import annotations

import math
import statistics
from collections import Counter, deque
from dataclasses import dataclass, replace
from typing import List, NamedTuple, Optional, Tuple

import numpy as np

from foa_estimator import imm
from foa_estimator.config import EstimatorConfig
from foa_estimator.initiator import FoaInitiator
from foa_estimator.types import (STATUS_DEGRADED, STATUS_INITIALIZING, STATUS_LOST, STATUS_TRACKING,
                                 DepthObservation, Estimate, FoaObservation, GaussianHypothesis)
from foa_estimator.updaters import make_updater
from foa_model import chi_square as chi2
from foa_model import compiled
from foa_model.measurement_model import MeasurementModelError
from foa_model.motion import accumulated_process_noise
from foa_model.state_layout import STATE_DIM


@dataclass(frozen=True)
class TrackState:
    """Everything the tracker changes per FOA (immutable, so snapshots are cheap)."""

    time: float = -math.inf
    hypotheses: Tuple[GaussianHypothesis, ...] = ()
    depth_cursor: float = -math.inf          # newest depth sample time already used
    consecutive_rejections: int = 0
    recent_rejections: Tuple[bool, ...] = ()  # gate outcomes of the last FOAs (True = rejected)
    last_accepted: float = -math.inf
    resolved_for: int = -1                   # FOAs since the ambiguity was resolved (-1: not resolved)
    inconsistent_for: int = 0                # FOAs the consistency monitor has been above its band
    batch: bool = False                      # still initialising: the batch fit is redone
    lost: bool = False

    @property
    def initialised(self) -> bool:
        return bool(self.hypotheses)


class _Side(NamedTuple):
    """The tracker's bookkeeping outside TrackState at one FOA of the window, which a roll-back
    for an out-of-order FOA restores with the state."""

    since_check: int        # FOAs since the batch check last ran
    batch: tuple            # the initial batch (the batch phase's FOAs)
    recent: tuple           # the batch check's record of recent FOAs
    turning: tuple          # ... and the track's |turn rate| at each of them
    stamps: tuple           # FOA stamps of the ping interval


def _merge(a: GaussianHypothesis, b: GaussianHypothesis) -> GaussianHypothesis:
    """One Gaussian with the mean and covariance of the two-component mixture."""
    top = max(a.log_weight, b.log_weight)
    wa, wb = math.exp(a.log_weight - top), math.exp(b.log_weight - top)
    total = wa + wb
    wa, wb = wa / total, wb / total
    x = wa * a.x + wb * b.x
    P = wa * (a.P + np.outer(a.x - x, a.x - x)) + wb * (b.P + np.outer(b.x - x, b.x - x))
    nis = a.nis if a.log_weight >= b.log_weight else b.nis
    return GaussianHypothesis(x, 0.5 * (P + P.T), top + math.log(total), nis)


def _separating_covariance(h: GaussianHypothesis) -> np.ndarray:
    """The covariance of a mode's most precise motion model (an IMM mode's; else the mode's
    own): FoaTracker._reduce merges two modes only if their positions are one under it too.
    The moment match of an IMM mode also holds its manoeuvre model's spread, the process noise
    of an AUV that may have manoeuvred (FoaTracker._seed_models adds a whole batch's worth):
    where the AUV may have gone, not how well the FOAs tell two optima apart. Judged by the
    moment matches alone, two optima of the batch 63 m apart (horizontal std: steady model
    11-13 m, moment match 35 m, manoeuvre model 80 m) were merged at the hand-over into one
    mode between them, which the filter then pulled onto the wrong optimum (foreign survey
    #103: 30 x the posterior CRLB, the truth covered in 1 % of the second half; 1.7 x and
    100 % now). Measured and not kept: all six states under this covariance (the steady
    model's velocity is tight: two modes 2-4 m apart scored 42-53 and stayed two, survey
    #319 2.2 -> 27.6 x) and the positions under it alone (modes apart in velocity merged,
    weave_ahead #36 at 9 kHz 1.0 -> 2.8 x)."""
    if h.model_covariances is None or not len(h.model_covariances) or not imm.models_current(h):
        # (no models, or models from before the mode was widened or merged: its own P)
        return h.P
    covs = np.asarray(h.model_covariances)[:, :STATE_DIM, :STATE_DIM]
    return covs[int(np.argmin(np.trace(covs[:, :3, :3], axis1=1, axis2=2)))]


def _fit_state(h: GaussianHypothesis) -> np.ndarray:
    """The state a batch fit of the mode starts from: its 7 turn states where the batch was
    fitted by a coordinated turn, else its 6."""
    return h.turn_state if h.turn_state is not None else h.x


def _mixture(hypotheses):
    """(weights normalised, the dominant's mean, covariance with the modes' spread)."""
    if len(hypotheses) == 1:
        return np.ones(1), hypotheses[0], hypotheses[0].P
    logw = np.array([h.log_weight for h in hypotheses])
    w = np.exp(logw - logw.max())
    w /= w.sum()
    dom = hypotheses[int(np.argmax(logw))]
    P = dom.P.copy()
    for wi, h in zip(w, hypotheses):
        d = h.x - dom.x
        P += wi * np.outer(d, d)
    return w, dom, P


class FoaTracker:
    """Stateful, deterministic estimator: feed observations in any order, read estimates."""

    def __init__(self, config: EstimatorConfig = EstimatorConfig()):
        config.validate()
        self.config = config
        self.updater = make_updater(config)
        self.initiator = FoaInitiator(config, self.updater.model)
        self._consistency_limit = float(chi2.ppf(config.consistency_probability, config.consistency_window))
        self._merge_limit = float(chi2.ppf(0.99, STATE_DIM))
        self._merge_limit_position = float(chi2.ppf(0.99, 3))
        self.counters: Counter = Counter()
        self.last_refusal = ""                  # why the newest refused input was refused
        self.track_id = 0
        self.last_good: Optional[Estimate] = None
        self._depth_used_until = -math.inf   # newest depth time any track has used (kept over resets)
        self.reset()

    # ---- bookkeeping --------------------------------------------------------------------
    def reset(self) -> None:
        if hasattr(self, "state"):
            self._depth_used_until = max(self._depth_used_until, self.state.depth_cursor)
        self.state = TrackState()
        self.window: List[FoaObservation] = []          # last N processed FOAs, in time order
        self.snapshots: List[TrackState] = []           # state before each window entry
        self._side_snapshots: List[tuple] = []          # ... and the bookkeeping outside it (_side)
        self.depths: List[DepthObservation] = []        # recent depth reports, time order
        self._pool: List[FoaObservation] = []           # FOAs collected for initialisation
        self._batch: List[FoaObservation] = []          # FOAs since the track started (batch refits)
        self._stamps: deque = deque(maxlen=25)          # recent processed stamps (ping interval)
        self._recent: deque = deque(maxlen=self.config.init_max_measurements)  # for the batch check
        self._turning: deque = deque(maxlen=self.config.init_max_measurements)  # ... and the track's |turn rate|
        self._interval_key, self._interval = None, None
        self._since_check = 0
        self._consecutive_too_old = 0
        self._attempted = False
        self._since_attempt = 0

    @property
    def counters_all(self) -> Counter:
        counts = Counter(self.counters)
        counts.update(self.initiator.counters)
        return counts

    def ping_interval(self) -> Optional[float]:
        """The AUV's ping interval [s] measured from the stamps (median spacing), None while unknown."""
        key = (len(self._stamps), self._stamps[-1] if self._stamps else None, self._stamps[0] if self._stamps else None)
        if key == self._interval_key:
            return self._interval
        times = sorted(self._stamps)
        diffs = [b - a for a, b in zip(times[:-1], times[1:]) if b - a > 1e-6]
        self._interval_key = key
        self._interval = statistics.median(diffs) if len(diffs) >= 2 else None
        return self._interval

    def _held_times(self):
        return [o.time for o in self.window] + [o.time for o in self._pool]

    # ---- input validation ---------------------------------------------------------------
    def _refuse(self, reason: str) -> bool:
        self.counters[reason] += 1
        self.last_refusal = reason
        return False

    def _valid_foa(self, obs: FoaObservation) -> bool:
        # One sum of every number of the observation: finite only if every entry is.
        try:
            finite = math.isfinite(float(obs.packed.sum()))
        except (ValueError, TypeError):
            finite = False
        if not finite:
            return self._refuse("foa_nonfinite")
        if obs.variance < 0:
            return self._refuse("foa_negative_variance")
        if obs.carrier_frequency <= 0 or obs.frequency <= 0:
            return self._refuse("foa_nonpositive_frequency")
        if abs(obs.frequency / obs.carrier_frequency - 1.0) > 0.05:
            # Over 5 % Doppler needs 75 m/s radial speed: not a vehicle, a wrong unit or carrier.
            return self._refuse("foa_implausible_doppler")
        return True

    def add_depth(self, obs: DepthObservation) -> bool:
        if not (math.isfinite(obs.time) and math.isfinite(obs.depth) and math.isfinite(obs.variance)):
            self.counters["depth_nonfinite"] += 1
            return False
        if obs.variance <= 0:
            self.counters["depth_nonpositive_variance"] += 1
            return False
        if obs.depth < -10.0:
            self.counters["depth_above_surface"] += 1
            return False
        if any(d.time == obs.time for d in self.depths):
            self.counters["depth_duplicate"] += 1
            return False
        self.depths.append(obs)
        self.depths.sort(key=lambda d: d.time)
        # Keep what any window or batch may still use; what is kept must not depend on when a
        # report arrived, only on the FOAs held.
        # (a batch a roll-back could restore counts too: the batch phase may end on an FOA that
        # an older one arriving later takes back)
        held = self._held_times() + [o.time for o in self._batch] + [side.batch[0].time for side in self._side_snapshots
                                                                      if side.batch]
        kept = [d for d in self.depths if d.time >= min(held) - 60.0] if held else self.depths
        kept = kept[-500:]
        if len(kept) < len(self.depths):
            # A report dropped before any update used it is lost data: counted (e.g. depth stamps
            # on an AUV clock that does not agree with the FOA stamps are never within reach).
            self._depth_used_until = max(self._depth_used_until, self.state.depth_cursor)
            # (both cuts take the oldest reports of the sorted list: what went is its head)
            dropped = self.depths[:len(self.depths) - len(kept)]
            unused = sum(1 for d in dropped if d.time > self._depth_used_until)
            if unused:
                self.counters["depth_dropped_unused"] += unused
                self.last_refusal = (f"{unused} depth report(s) dropped unused: stamped outside the FOAs' time "
                                     "(the AUV's clock and the FOA stamps may disagree)")
        self.depths = kept
        return True

    # ---- the main entry -----------------------------------------------------------------
    def add_foa(self, obs: FoaObservation) -> Optional[Estimate]:
        """Process one FOA; returns the new estimate, or None while none can be made."""
        if not self._valid_foa(obs):
            return None
        if self._is_time_jump(obs.time):
            # The clock went back past the window (a bag loop, a restarted simulation): this is
            # a new run, not a stream of late messages. Start over instead of rejecting it all.
            self.counters["time_jump_reset"] += 1
            self.reset()
        held = self._held_times()
        if any(o.time == obs.time and o.sequence == obs.sequence for o in self.window + self._pool):
            self.counters["foa_duplicate"] += 1
            return None
        interval = self.ping_interval()
        if interval is not None and held:
            nearest = min(abs(obs.time - t) for t in held)
            if nearest < self.config.min_foa_spacing * interval:
                self.counters["foa_rate_limited"] += 1
                return None
        if not self.state.initialised:
            return self._initialise_with(obs)
        if interval is not None and obs.time - self.state.last_accepted > self.config.lost_missed_pings * interval:
            # Nothing accepted for many pings (a gap in the data, a long outage): the
            # constant-velocity prediction is void. Start again from what comes next.
            self.counters["lost_gap_reinitialise"] += 1
            lost = self._lost_estimate(obs.time, "gap: re-initialising")
            self._restart([])
            self._initialise_with(obs)
            return lost
        if obs.time < self.window[0].time:
            self.counters["foa_older_than_window"] += 1
            self._consecutive_too_old += 1
            return None
        self._consecutive_too_old = 0
        if obs.time < self.window[-1].time:
            return self._reprocess_with(obs)
        return self._process(obs)

    def _is_time_jump(self, t: float) -> bool:
        times = self._held_times()
        if not times:
            return False
        newest, oldest = max(times), min(times)
        span = max(newest - oldest, self.config.time_jump_tolerance)
        far_back = t < oldest - max(2.0 * span, self.config.time_jump_tolerance)
        # A few FOAs in a row older than the window also mean the clock went back.
        repeated = t < oldest and self._consecutive_too_old >= 2
        return far_back or repeated

    def _reprocess_with(self, obs: FoaObservation) -> Estimate:
        """An FOA inside the window but out of order: roll back and redo in time order."""
        self.counters["foa_out_of_order_reprocessed"] += 1
        index = next(i for i, o in enumerate(self.window) if o.time > obs.time)
        later = self.window[index:]
        self.state = self.snapshots[index]
        del self.window[index:]
        del self.snapshots[index:]
        # The bookkeeping outside the state goes back too (the batch check's record and schedule,
        # the stamps of the ping interval, the initial batch: a batch phase that ended on a later
        # FOA resumes with its batch): processed again below, the later FOAs would be in it
        # twice, or the batch lost, and the result would depend on the order the FOAs arrived in.
        self._restore_side(self._side_snapshots[index])
        del self._side_snapshots[index:]
        self._batch = [b for b in self._batch if not any(b is o for o in later)]
        result = self._process(obs)
        for o in later:
            if self.state.initialised:
                result = self._process(o) or result
        return result

    # ---- one FOA on the track -----------------------------------------------------------
    def _side(self) -> _Side:
        return _Side(self._since_check, tuple(self._batch), tuple(self._recent), tuple(self._turning),
                     tuple(self._stamps))

    def _restore_side(self, side: _Side) -> None:
        self._since_check, self._batch = side.since_check, list(side.batch)
        for store, items in zip((self._recent, self._turning, self._stamps), (side.recent, side.turning, side.stamps)):
            store.clear()
            store.extend(items)

    def _enter_window(self, obs: FoaObservation) -> None:
        self.snapshots.append(self.state)
        self._side_snapshots.append(self._side())
        self.window.append(obs)
        if obs.time not in self._stamps:     # (a seeded window's FOAs are stamped already)
            self._stamps.append(obs.time)
        if len(self.window) > self.config.window_size:
            del self.window[0]
            del self.snapshots[0]
            del self._side_snapshots[0]

    def _process(self, obs: FoaObservation) -> Optional[Estimate]:
        if self.state.batch:
            return self._process_batch(obs)
        cfg = self.config
        self._enter_window(obs)
        state = self.state
        interval = self.ping_interval()
        gap = obs.time - state.last_accepted
        updated, outcomes, used_depth = [], [], 0
        for h in state.hypotheses:
            new, outcome, used_depth = self._step_hypothesis(h, obs, state)
            if outcome.outcome == "undefined":
                self.counters["foa_model_undefined"] += 1
            updated.append(new)
            outcomes.append(outcome)
        order = sorted(range(len(updated)), key=lambda i: -updated[i].log_weight)
        updated = [updated[i] for i in order]
        outcomes = [outcomes[i] for i in order]
        accepted, nis = outcomes[0].accepted, outcomes[0].nis
        hyps, resolved_for, reason = self._manage_modes(updated, state.resolved_for, order[0] != 0)
        depth_cursor = max([state.depth_cursor] + [d.time for d in self.depths if d.time <= obs.time])
        rejections = 0 if accepted else state.consecutive_rejections + 1
        recent = (state.recent_rejections + (not accepted,))[-20:]
        if not accepted:
            self.counters["foa_gated_outlier"] += 1
        # Consistency: the dominant mode's summed NIS against its chi-square band.
        history = hyps[0].nis
        inconsistent = len(history) >= cfg.consistency_window and sum(history) > self._consistency_limit
        inconsistent_for = state.inconsistent_for + 1 if inconsistent else 0
        lost_reason = ""
        if rejections >= cfg.reinit_after_rejections or sum(recent) >= cfg.reinit_after_rejections:
            lost_reason = f"{sum(recent)} of the last {len(recent)} FOAs rejected: re-initialising"
            self.counters["lost_rejections_reinitialise"] += 1
        elif inconsistent_for >= cfg.consistency_reinit_after:
            lost_reason = "innovations inconsistent with the track: re-initialising"
            self.counters["lost_inconsistent_reinitialise"] += 1
        elif (speed := math.hypot(hyps[0].x[3], hyps[0].x[4])) > cfg.search_max_speed:
            # Faster than any AUV the search allows for: a track running away (a wrong turn
            # sense, a diverged velocity) is not followed until the NIS monitor catches up.
            lost_reason = (f"estimated speed {speed:.1f} m/s above "
                           f"search_max_speed {cfg.search_max_speed:g} m/s: re-initialising (a faster "
                           "vehicle: raise search_max_speed)")
            self.counters["lost_implausible_speed_reinitialise"] += 1
        elif rejections == cfg.widen_after_rejections:
            self.counters["covariance_widened"] += 1
            hyps = [replace(h, P=h.P * cfg.covariance_inflation) for h in hyps]
            reason = f"{rejections} FOAs rejected in a row: covariance widened"
        elif inconsistent:
            reason = reason or f"innovations above their {cfg.consistency_probability:.3g} band"
            self.counters["consistency_degraded"] += 1
        self.state = TrackState(obs.time, tuple(hyps), depth_cursor, rejections, recent,
                                obs.time if accepted else state.last_accepted, resolved_for, inconsistent_for,
                                False, False)
        self._recent.append(obs)
        self._turning.append(abs(self.turn_rate()))
        if not lost_reason:
            reason = self._batch_check() or reason
        if lost_reason:
            estimate = self._lost_estimate(obs.time, lost_reason)
            self._restart(self.window[-cfg.window_size:])
            return estimate
        degraded_gap = cfg.degraded_missed_pings * interval if interval else math.inf
        if not reason and gap > degraded_gap:
            reason = f"{gap:.0f} s since the last accepted FOA"
        if not reason and not accepted:
            reason = "FOA rejected by the gate"
        return self._estimate(obs.time, nis, accepted, used_depth, reason)

    def _batch_check(self) -> str:
        """Every `batch_check_every` FOAs: is the track's dominant mode still one the recent
        batch admits? The batch's best constant-velocity fits (global search, seeded with the
        track too) are its modes. A filter locked on a wrong state (a confident EKF whose
        covariance shrank faster than its error) fails the check, and its modes are replaced
        by the batch's, when all of these hold:
        - the batch scores the track much worse than its best fit: a likelihood-ratio test on
          the same data (track chi-square - best > batch_check_chi2), the best fit within its
          99 % chi-square point (one constant velocity explains the batch). The track is
          scored at the turn rate that suits it best (FoaInitiator.batch_chi2 with
          free_turn_rate; its six states fixed): scored at one constant velocity, the truth of
          an AUV on a 0.003-0.02 rad/s arc loses 130-580 chi-square units to a straight fit
          hundreds of metres off (tests/test_estimator_batch_check.py), and on foreign weave
          #101 the check replaced a right track (second-half RMSE 2.19 x the PCRLB, 1.28 x
          without the replacement);
        - the track's own covariance excludes every mode of the batch (99.99 %; a singular one
          excludes nothing): the batch's ambiguity is no reason to disturb a track that is one
          of its modes. (The modes' covariances are not summed in: they carry the velocity
          wander the fits allow for, 13 m where the track knows 1.5 m, and would hide a
          track locked 36 m off);
        - at least one of the batch's modes is Gaussian-looking (FoaInitiator.nonlinearity
          within init_max_nonlinearity; init_max_nonlinearity <= 1 lifts this, as it lifts the
          batch phase's handover rule): a short batch's optimum can sit in a curved valley far
          narrower than its error (measured: 40 FOAs at T0 = 1 s replaced a 1.4 m-std track by
          a fit 60 m off, foreign T0_1s #105). Known limit: with noise-free GPS (zero USV
          velocity variance) even the right fit of an orbiting USV measures 415 and the check
          cannot correct; with GPS noise it measures 1.4.
        No check while the track has turned within the batch: its state moved back at one
        constant velocity is no score for it, and a straight fit (with the velocity wander it
        allows for) explains the FOAs of a real turn with a wrong state and a good chi-square
        (tried: scoring a turning track by its own NIS against the straight fit corrected
        correct tracks in real 0.03-0.05 rad/s turns at T0 = 1-2 s to fits 70 m off).
        Returns a reason when it corrected."""
        cfg = self.config
        self._since_check += 1
        if not cfg.batch_check_every or self._since_check < cfg.batch_check_every:
            return ""
        if len(self._recent) < self._recent.maxlen:
            # A short batch has ghost optima of its own (the reason the initiator carries
            # hypotheses): it cannot arbitrate against a track; wait for the full batch.
            return ""
        self._since_check = 0
        if max(self._turning) > cfg.batch_check_max_turn_rate:
            # Only a turn the track believes in counts: a mode's start probabilities, which
            # favour the manoeuvre models, do not stop the check.
            self.counters["batch_check_skipped_manoeuvre"] += 1
            return ""
        state = self.state
        track = state.hypotheses[0]
        pool = list(self._recent)
        track_chi = self.initiator.batch_chi2(track.x, pool, self.depths, free_turn_rate=True)
        found = self.initiator.initiate(pool, self.depths, extra_seeds=[h.x for h in state.hypotheses])
        if not found:
            self.counters["batch_check_no_fit"] += 1
            return ""
        self.counters["batch_check"] += 1
        best_chi = -2.0 * found[0].log_weight
        if track_chi - best_chi <= cfg.batch_check_chi2:
            return ""
        dof = len(pool) + len([d for d in self.depths if pool[0].time - 30.0 <= d.time <= pool[-1].time]) - STATE_DIM
        if best_chi > chi2.ppf(0.99, max(dof, 1)):
            self.counters["batch_check_not_constant_velocity"] += 1
            return ""
        try:
            apart = min(float((h.x[:3] - track.x[:3]) @ np.linalg.solve(track.P[:3, :3], h.x[:3] - track.x[:3]))
                        for h in found)
        except np.linalg.LinAlgError:
            apart = math.nan
        if not apart > chi2.ppf(0.9999, 3):
            self.counters["batch_check_track_is_a_mode"] += 1
            return ""
        if cfg.init_max_nonlinearity > 1.0 and not any(
                self.initiator.nonlinearity(_fit_state(h), pool, self.depths) <= cfg.init_max_nonlinearity
                for h in found):
            self.counters["batch_check_not_gaussian"] += 1
            return ""
        self.counters["batch_check_corrected"] += 1
        # The batch's modes start their motion models as at the batch phase's end: with the
        # fit's covariance alone (the fit's own velocity wander, 1e-6 m^2/s^4 in the run config)
        # a correction in case 2's arcs published a 0.03 m/s velocity std 0.5 m/s off, NEES6 481
        # (closed loop, LinearFollow seed 100, 1383 s).
        found = self._seed_batch_modes(found, [o.time for o in pool])
        self.state = replace(state, hypotheses=tuple(found), resolved_for=-1, inconsistent_for=0)
        return f"corrected by the batch check (track chi2 {track_chi:.0f} vs {best_chi:.0f} over {len(pool)} FOAs)"

    def _step_hypothesis(self, h: GaussianHypothesis, obs: FoaObservation, state: TrackState):
        """One mode through one FOA: predict (constant velocity), the depth reports since the
        last FOA, the FOA update; its weight grows by the FOA's log-likelihood.
        Returns (new mode, UpdateOutcome, depth reports used).
        With motion_model "imm" the mode is an IMM of constant-velocity models (foa_estimator.imm):
        mixing, each model's predict + depth + FOA update through the same updater, model
        probabilities, moment-matched output; the weight grows by log sum_j c_j L_j."""
        cfg = self.config
        if cfg.motion_model == "imm":
            reports = self._depth_reports(state.depth_cursor, obs.time)
            kernel_args = self.updater.kernel_args
            if kernel_args is not None:
                # The whole IMM cycle in one compiled call (imm.step_compiled: the same kernels
                # as the generic step below, without its per-model Python calls).
                rows = np.array([(d.time - obs.time, -d.depth, d.variance) for d in reports],
                                dtype=float).reshape(len(reports), 3)
                new, outcome, used, gated = imm.step_compiled(
                    imm.motion(cfg), h, obs.time - state.time, rows, self.updater.depth_gate,
                    self.updater.config.min_variance, obs.packed, kernel_args, cfg.consistency_window, cfg.min_variance)
                if reports:
                    self.counters["depth_gated_outlier"] += gated
                return new, outcome, used

            def depth(x, P, count):
                if not reports:
                    return x, P, 0
                before = self.counters["depth_gated_outlier"]
                result = self._apply_depths(x, P, reports, obs.time)
                if not count:
                    self.counters["depth_gated_outlier"] = before
                return result

            return imm.step(imm.motion(cfg), h, obs.time - state.time, depth,
                            lambda x, P: self.updater.update(x, P, obs, self.window, obs.time),
                            cfg.consistency_window, cfg.min_variance)
        x, P = compiled.cv_predict(h.x, h.P, obs.time - state.time, cfg.accel_noise_variance)
        P = compiled.make_pd(P, cfg.min_variance)
        x, P, used_depth = self._depth_updates(x, P, state.depth_cursor, obs.time)
        outcome = self.updater.update(x, P, obs, self.window, obs.time)
        nis = (h.nis + (outcome.nis,))[-cfg.consistency_window:] if outcome.accepted else h.nis
        return GaussianHypothesis(outcome.x, outcome.P, h.log_weight + outcome.log_likelihood, nis), outcome, used_depth

    def model_probabilities(self):
        """(names, probabilities) of the published (dominant) mode's motion models: ("cv",), (1.0,)
        for the single model; the IMM's start probabilities while its models have not yet
        seen an FOA (batch phase); ((), ()) without a track."""
        if not self.state.hypotheses:
            return (), ()
        mot = imm.motion(self.config)
        h = max(self.state.hypotheses, key=lambda k: k.log_weight)
        probabilities = h.model_probabilities if len(h.model_probabilities) == mot.size else mot.initial
        return mot.names, tuple(float(p) for p in probabilities)

    def manoeuvre_probability(self) -> float:
        """The published mode's probability of its manoeuvre models (imm.ImmMotion.manoeuvre)."""
        if not self.state.hypotheses:
            return 0.0
        mot = imm.motion(self.config)
        h = max(self.state.hypotheses, key=lambda k: k.log_weight)
        probabilities = h.model_probabilities if len(h.model_probabilities) == mot.size else mot.initial
        return float(np.dot(probabilities, mot.manoeuvre))

    def turn_rate(self) -> float:
        """The published mode's turn rate [rad/s, CCW]: sum_j mu_j w_j over its motion models
        (0 for constant-velocity models and without a track)."""
        if not self.state.hypotheses:
            return 0.0
        h = max(self.state.hypotheses, key=lambda k: k.log_weight)
        if h.model_means is None and h.turn_state is not None:
            return float(h.turn_state[6])      # a batch fitted by a coordinated turn
        if h.model_means is None or len(h.model_probabilities) != len(h.model_means):
            return 0.0
        return float(np.dot(h.model_probabilities, h.model_means[:, 6]))

    def _depth_updates(self, x, P, cursor, now):
        return self._apply_depths(x, P, self._depth_reports(cursor, now), now)

    def _depth_reports(self, cursor, now):
        """The depth reports an update at `now` applies, in order: those since the cursor (the
        rolling sequential EKF: the newest only, reused at every window)."""
        if self.updater.reuses_newest_depth:
            newest = self._newest_depth(now)
            return [] if newest is None else [newest]
        return [d for d in self.depths if cursor < d.time <= now + 1e-9]

    def _apply_depths(self, x, P, reports, now):
        used = 0
        for d in reports:
            x, P, ok = self.updater.depth_update(x, P, d, now)
            if ok:
                used += 1
            else:
                self.counters["depth_gated_outlier"] += 1
        return x, P, used

    def _newest_depth(self, now):
        for d in reversed(self.depths):
            if d.time <= now + 1e-9:
                return d
        return None

    def _reduce(self, hyps):
        """Modes best first, those far behind pruned, those that are one mode merged."""
        hyps = sorted(hyps, key=lambda h: -h.log_weight)
        best = hyps[0].log_weight
        if len(hyps) == 1:
            return hyps
        kept, precise = [], []     # precise[i]: kept[i]'s separating covariance
        for h in hyps:
            if best - h.log_weight > self.config.prune_log_ratio:
                self.counters["mode_pruned"] += 1
                continue
            h_precise = _separating_covariance(h)
            for i, k in enumerate(kept):
                d = h.x - k.x
                try:
                    close = (float(d @ np.linalg.solve(h.P + k.P, d)) < self._merge_limit
                             and float(d[:3] @ np.linalg.solve((h_precise + precise[i])[:3, :3], d[:3]))
                             < self._merge_limit_position)
                except np.linalg.LinAlgError:
                    close = False
                if close:
                    # A merged mode has no motion models of its own yet: its separating
                    # covariance is the merge of its parts' (else a third optimum would be
                    # judged by the broad moment match, review: two optima 60 m apart merged
                    # once a third mode 5 m from one of them had been merged into it).
                    precise[i] = _merge(GaussianHypothesis(k.x, precise[i], k.log_weight),
                                        GaussianHypothesis(h.x, h_precise, h.log_weight)).P
                    kept[i] = _merge(k, h)
                    self.counters["mode_merged"] += 1
                    break
            else:
                kept.append(h)
                precise.append(h_precise)
        return sorted(kept, key=lambda h: -h.log_weight)

    def _manage_modes(self, hyps, resolved_for, dominant_changed):
        """Prune, merge, resolve: returns (modes best first, resolved_for, reason).

        Two modes whose means are within the 99 % region of their summed covariances, and
        whose positions are within that of their most precise motion models' position
        covariances (_separating_covariance), are one mode split in two (a broad posterior,
        not a mirror): they are merged by moment matching (Salmond's mixture reduction) with
        their likelihoods added."""
        cfg = self.config
        kept = self._reduce(hyps)
        kept = kept[:cfg.max_hypotheses]
        reason = ""
        if dominant_changed:
            self.counters["mode_reversal"] += 1
        if len(kept) == 1:
            return kept, (resolved_for + 1 if resolved_for >= 0 else 0), reason
        lead = kept[0].log_weight - kept[1].log_weight
        if lead >= cfg.resolve_log_ratio:
            if resolved_for < 0:
                self.counters["ambiguity_resolved"] += 1
            resolved_for += 1
            if resolved_for >= cfg.runner_up_probation:
                self.counters["runner_up_dropped"] += 1
                kept = kept[:1]
            return kept, resolved_for, reason
        if resolved_for >= 0:
            # The runner-up came back within the decisive ratio: the resolution is reopened.
            self.counters["ambiguity_reopened"] += 1
        return kept, -1, f"ambiguous: {len(kept)} hypotheses"

    # ---- initialisation -----------------------------------------------------------------
    def _initialise_with(self, obs: FoaObservation) -> Optional[Estimate]:
        cfg = self.config
        self._pool.append(obs)
        self._pool.sort(key=lambda o: o.time)
        self._pool = self._pool[-cfg.init_max_measurements:]
        self._stamps.append(obs.time)
        if cfg.prior_mean is not None and self.track_id == 0:
            # The prior describes the start only: after a loss the track re-initialises from
            # the measurements.
            x0 = np.asarray(cfg.prior_mean, dtype=float)
            P0 = np.diag(cfg.prior_covariance)
            pool, self._pool = self._pool, []
            self._start([GaussianHypothesis(x0, P0)], pool[0].time, batch=False)
            result = None
            for o in pool:
                result = self._process(o) or result
            return result
        if len(self._pool) < cfg.window_size:
            return None
        # The global search is the expensive part: retry it every few FOAs, not every one.
        self._since_attempt += 1
        if self._attempted and self._since_attempt < cfg.init_retry_every:
            return None
        self._attempted, self._since_attempt = True, 0
        hypotheses = self.initiator.initiate(self._pool, self.depths)
        if not hypotheses:
            self.counters["init_deferred"] += 1
            return None
        pool, self._pool = self._pool, []
        newest = pool[-1].time
        self._start(hypotheses, newest, batch=True)
        self._batch = list(pool)
        # The batch that initialised the state seeds the rolling window; it is not reused
        # by the consistent methods (its information is already in the initial covariance).
        for o in pool[-cfg.window_size:]:
            self.snapshots.append(self.state)
            self._side_snapshots.append(self._side())
            self.window.append(o)
        self.state = replace(self.state, depth_cursor=max([-math.inf] + [d.time for d in self.depths
                                                                         if d.time <= newest]))
        return self._estimate(newest, float("nan"), True, 0, "")

    def _start(self, hypotheses, time, batch):
        ordered = sorted(hypotheses, key=lambda h: -h.log_weight)
        self.state = TrackState(time=time, hypotheses=tuple(ordered), last_accepted=time, batch=batch)
        self.track_id += 1
        self.counters["initialised"] += 1

    def _process_batch(self, obs: FoaObservation) -> Estimate:
        """While initialising: the track is the batch fit itself, redone at every FOA on the
        growing batch (a moving-horizon estimate, robust to the nonlinearity the filter's
        recursion would meet with a broad covariance): locally from the current modes, and
        globally every `init_retry_every` FOAs. The batch phase ends when the track is
        precise, unambiguous and its fit Gaussian (FoaInitiator.nonlinearity within
        init_max_nonlinearity), or the batch is full; the filter takes over from there."""
        cfg = self.config
        self._enter_window(obs)
        state = self.state
        self._batch.append(obs)
        self._batch = self._batch[-cfg.init_max_measurements:]
        predicted = []
        for h in state.hypotheses:
            if h.turn_state is not None:
                x7, P7 = compiled.ct_predict(h.turn_state, h.turn_covariance, obs.time - state.time,
                                             cfg.accel_noise_variance, max(cfg.imm_turn_rate_noises, default=0.0))
                predicted.append(GaussianHypothesis.of_turn(x7, P7, h.log_weight, h.turn_log_ratio))
                continue
            x, P = compiled.cv_predict(h.x, h.P, obs.time - state.time, cfg.accel_noise_variance)
            predicted.append(GaussianHypothesis(x, P, h.log_weight))
        seeds = [_fit_state(h) for h in predicted]
        if len(self._batch) % cfg.init_retry_every == 0:
            hyps = self.initiator.initiate(self._batch, self.depths, extra_seeds=seeds)
            self.counters["init_batch_search"] += 1
        else:
            hyps = self.initiator.refine(seeds, self._batch, self.depths)
        accepted = bool(hyps)
        if not hyps:
            self.counters["init_batch_fit_failed"] += 1
            hyps = predicted
        hyps = self._reduce(hyps)
        lead = hyps[0].log_weight - hyps[1].log_weight if len(hyps) > 1 else math.inf
        resolved = lead >= cfg.resolve_log_ratio
        if resolved and len(hyps) > 1 and state.resolved_for < 0:
            self.counters["ambiguity_resolved"] += 1
        resolved_for = state.resolved_for + 1 if resolved and state.resolved_for >= 0 else (0 if resolved else -1)
        std = math.sqrt(max(hyps[0].P[0, 0], hyps[0].P[1, 1]))
        full = len(self._batch) >= cfg.init_max_measurements
        done = full or (std <= cfg.tracking_max_position_std and resolved)
        curved = ""
        if done and not full and cfg.init_max_nonlinearity > 1.0:
            # Precise by its linearised covariance, but is the fit Gaussian? A short batch's
            # chi-square can be a curved valley whose linearisation is far narrower than the
            # error (a fit 39 m off with an 8.6 m std): the batch goes on until it is.
            departure = self.initiator.nonlinearity(_fit_state(hyps[0]), self._batch, self.depths)
            if departure > cfg.init_max_nonlinearity:
                done = False
                self.counters["init_batch_not_gaussian"] += 1
                curved = (f"initialising: the batch fit is not Gaussian yet (chi-square {departure:.3g} x its "
                          "quadratic at 2 sigma)")
        batch_times = [o.time for o in self._batch]
        if done:
            self.counters["init_batch_done"] += 1
            if resolved:
                hyps = hyps[:1] if resolved_for >= cfg.runner_up_probation else hyps
            self._batch = []
        if accepted:
            # (a failed fit's modes are the predicted ones, whose covariance already holds it)
            hyps = self._seed_batch_modes(hyps, batch_times)
        depth_cursor = max([state.depth_cursor] + [d.time for d in self.depths if d.time <= obs.time])
        self.state = TrackState(obs.time, tuple(hyps), depth_cursor, 0, (),
                                obs.time if accepted else state.last_accepted, resolved_for, 0, not done, False)
        reason = "" if accepted else "batch fit failed: modes predicted"
        if not reason and len(hyps) > 1 and not resolved:
            reason = f"ambiguous: {len(hyps)} hypotheses"
        return self._estimate(obs.time, float("nan"), accepted, 0, reason or curved, initialising=bool(curved))

    def _seed_batch_modes(self, hyps, times) -> list:
        """The modes of a batch fit over FOAs at `times` with their IMM models seeded
        (_seed_models; the batch's process noises computed once for all of them); unchanged
        with a single motion model or a batch of fewer than two FOAs."""
        if self.config.motion_model != "imm" or len(times) < 2:
            return list(hyps)
        noises = self._model_batch_noises(times)
        return [self._seed_models(h, noises) for h in hyps]

    def _model_batch_noises(self, times) -> list:
        """[(model index, the process noise the batch's span adds at that model's acceleration
        noise beyond the fit's own)] for the models noisier than the fit: one per batch, shared
        by its hypotheses. On every axis, cv_heading's too: its split (noise across the course
        alone) is for its predictions. Seeded split as well, a foreign bag of a diving AUV
        (tests/test_estimator_foreign.py, diving_auv_overhead) was never covered, and the
        closed loop's case-2 MAS moved from 2.35 to 2.53 m/s (session 18)."""
        mot = imm.motion(self.config)
        extras = [(j, float(mot.accel_variances[j]) - self.config.init_accel_variance) for j in range(mot.size)]
        return [(j, accumulated_process_noise(times, extra)) for j, extra in extras if extra > 0.0]

    def _seed_models(self, h: GaussianHypothesis, noises) -> GaussianHypothesis:
        """In the batch phase and at its end: the IMM's models start from the batch fit, each
        with the covariance of its own motion (the fit's, plus its entry of noises, on every axis:
        _model_batch_noises): a manoeuvre model says the AUV may have manoeuvred during the
        batch, which a fit at the steady noise cannot see. The mode's (x, P) is their moment
        match."""
        means, covs, mu = imm._models_of(h, imm.motion(self.config))
        means, covs = means.copy(), covs.copy()
        for j, noise in noises:
            covs[j, :6, :6] += noise
        x, P = imm.combine(means[:, :6].copy(), covs[:, :6, :6].copy(), mu)
        return replace(h, x=x, P=P, model_means=means, model_covariances=covs,
                       model_probabilities=tuple(float(m) for m in mu), model_anchor=(x, P))

    def _restart(self, seed_pool):
        """Drop the track; the next FOAs (after seed_pool, the recent ones) re-initialise it."""
        depths = list(self.depths)
        stamps = list(self._stamps)
        self.reset()
        self.depths = depths
        self._stamps.extend(stamps)
        self._pool = list(seed_pool)

    # ---- output -------------------------------------------------------------------------
    def window_crlb(self, x) -> np.ndarray:
        """diag of the inverse Fisher information of the current window (N FOAs + the newest
        depth) at x; -1 everywhere where unobservable."""
        if not self.window:
            return np.full(STATE_DIM, -1.0)
        w = self.window
        now = w[-1].time
        m = self.updater.model
        ok, info = compiled.window_information_packed(
            x, np.stack([o.packed for o in w]), now, m.sound_speed, m.model_delay, m.sound_speed_std ** 2, m.k_e_db,
            m.path_loss_exponent, m.reference_distance, m.min_variance)
        if not ok:
            return np.full(STATE_DIM, -1.0)
        newest = self._newest_depth(now)
        if newest is not None:
            dt = newest.time - now
            info[2, 2] += 1.0 / newest.variance
            info[2, 5] += dt / newest.variance
            info[5, 2] += dt / newest.variance
            info[5, 5] += dt * dt / newest.variance
        bound = np.empty(STATE_DIM)
        return bound if compiled.crlb_bound(info, 1e12, bound) else np.full(STATE_DIM, -1.0)

    def _lost_estimate(self, time, reason) -> Estimate:
        good = self.last_good
        self.counters["status_lost"] += 1
        return Estimate(time, None if good is None else good.x, None if good is None else good.P, STATUS_LOST,
                        reason, np.full(STATE_DIM, -1.0), len(self.window), 0, float("nan"), False, 0, 0.0,
                        self.track_id)

    def _estimate(self, time, nis, accepted, used_depth, reason, initialising=False) -> Estimate:
        """initialising: the status is INITIALIZING whatever the std (the batch fit's
        covariance does not describe its error yet)."""
        cfg = self.config
        state = self.state
        weights, dom, P = _mixture(state.hypotheses)
        ambiguous = len(state.hypotheses) > 1 and state.resolved_for < 0
        if not ambiguous:
            P = dom.P
        std = math.sqrt(max(P[0, 0], P[1, 1]))
        if not (np.all(np.isfinite(dom.x)) and np.all(np.isfinite(P))) or std > cfg.max_position_std:
            self.counters["output_withheld_uncertain"] += 1
            return self._lost_estimate(time, f"estimate withheld: position std {std:.3g} m > "
                                             f"{cfg.max_position_std:g} m")
        good = self.last_good
        if good is not None and good.track_id == self.track_id:
            allowed = cfg.max_jump + cfg.search_max_speed * abs(time - good.time)
            if np.linalg.norm(dom.x[:3] - good.x[:3]) > allowed:
                self.counters["output_withheld_jump"] += 1
                estimate = self._lost_estimate(time, "estimate withheld: it jumped "
                                                     f"{np.linalg.norm(dom.x[:3] - good.x[:3]):.0f} m")
                self._restart(self.window[-cfg.window_size:])
                return estimate
        crlb = self.window_crlb(dom.x)
        if std > cfg.tracking_max_position_std or initialising:
            status, reason = STATUS_INITIALIZING, reason or f"initialising: position std {std:.1f} m"
        elif ambiguous:
            status = STATUS_DEGRADED
            reason = reason or f"ambiguous: {len(state.hypotheses)} hypotheses, dominant weight {weights[0]:.2f}"
        elif reason:
            # (The window's own CRLB may be unobservable while the track is not: the crlb
            # field says so; the status is the track's.)
            status = STATUS_DEGRADED
        else:
            status = STATUS_TRACKING
        estimate = Estimate(time, dom.x.copy(), P.copy(), status, reason, crlb, len(self.window), used_depth, nis,
                            accepted, len(state.hypotheses), float(weights[0]), self.track_id)
        self.last_good = estimate
        return estimate
