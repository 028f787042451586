"""EstimatorConfig: every number the estimator core uses, with its unit and why its default
holds beyond our own simulator (estimator.yaml documents the same for the node).

Nothing here assumes the ping interval T0, the carrier f0, the depth, the datum or the GPS
rate: the ping interval is measured from the FOA stamps (gaps are counted in measured ping
intervals), the carrier comes with every message, the depth from the depth reports (or a
search over depths without them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

METHODS = ("iterated_ekf", "rolling_sequential_ekf", "ekf")
MOTION_MODELS = ("cv", "imm")


@dataclass(frozen=True)
class EstimatorConfig:
    method: str = "iterated_ekf"
    window_size: int = 8                   # N FOA measurements per window (>= 6)
    sound_speed: float = 1500.0            # c0 [m/s]
    sound_speed_std: float = 1.0           # sigma_c [m/s]: seasonal/depth variation of c around c0
    accel_noise_variance: float = 1e-4     # the filter's sigma_u_a^2 [m^2/s^4]: an AUV on a leg under speed/heading control
    # sigma_u_a^2 the initial constant-velocity fit allows for (None: accel_noise_variance).
    init_accel_noise_variance: Optional[float] = None
    k_e_db: float = -100.0                 # eqs. 11-12 (the paper's values)
    reference_distance: float = 1.0
    path_loss_exponent: float = 2.0
    gate_probability: float = 0.9999       # NIS gate (chi-square, 1 dof)
    depth_gate_probability: float = 0.9999
    iterations: int = 5                    # iterated EKF Gauss-Newton steps
    widen_after_rejections: int = 4        # consecutive gated FOAs before widening P
    reinit_after_rejections: int = 10      # ... before declaring lost and re-initialising
    covariance_inflation: float = 10.0     # factor on P when widening
    degraded_missed_pings: float = 5.0     # ping intervals without an accepted FOA: degraded
    lost_missed_pings: float = 60.0        # ping intervals without an accepted FOA: lost, re-initialise
    time_jump_tolerance: float = 1.0       # [s] a stamp this far before the window: clock reset
    search_radius: float = 600.0           # [m] initial search around the USV (acoustic range of a modem-class link)
    search_grid_step: float = 10.0         # [m]
    search_max_speed: float = 4.0          # [m/s] AUV speed bound of the search and of a track (survey AUVs: 1-2.5 m/s)
    search_max_depth: float = 300.0        # [m], used only without a depth report
    init_candidates: int = 8               # grid optima refined by least squares
    init_max_measurements: int = 40        # FOAs the batch initial fit may use (>= window_size)
    init_retry_every: int = 4              # FOAs between batch fits while the track is initialising
    init_outlier_sigma: float = 4.0        # residuals beyond this are trimmed from the initial fit
    init_fit_probability: float = 1e-6     # a fit whose chi-square p-value is below this is refused
    init_covariance_inflation: float = 1.0  # variance factor on the initial fit's covariance
    init_hypothesis_chi2: float = 18.0     # keep initial optima within this chi-square of the best (2 x resolve_log_ratio)
    # The batch phase ends on a fit only where its chi-square is quadratic: at the +-2 sigma
    # points of its Fisher covariance (each principal axis) the chi-square rises by 4 / this
    # to 4 x this. A short batch's chi-square can be a curved valley: its linearised
    # covariance then describes neither the valley nor the error, and a track handed over on
    # it goes TRACKING confidently wrong (tests/test_estimator_batch_gaussian.py: a USV
    # orbiting the AUV, after 12 FOAs a fit 39 m off with a 9 m std, its chi-square 18 x the
    # quadratic's; after 30 FOAs right and 1.02 x; the third-party bag of tests/test_replay.py
    # the same). <= 1 disables the check.
    init_max_nonlinearity: float = 2.0
    # A batch the AUV turned through is fitted by a coordinated turn too (the 7-state
    # [x y z vx vy vz w] of the IMM's turn models, foa_model.compiled.ct_transition), with a
    # prior w ~ N(0, init_turn_rate_std^2) [rad/s] (0: constant velocity only). The turn fit
    # replaces the straight one where its chi-square is lower by more than init_turn_chi2 (a
    # likelihood-ratio test of the one extra parameter at 0.1 %): a straight fit of a turning
    # AUV lags its velocity (case 4's 0.05 rad/s turns: handed over 6-17 m and 1 m/s off with a
    # 7 m std, NEES6 in the hundreds). 0.1 rad/s: the rate a survey AUV turns at, at most.
    init_turn_rate_std: float = 0.1
    init_turn_chi2: float = 10.83
    max_hypotheses: int = 4                # modes carried at once
    resolve_log_ratio: float = 9.0         # log likelihood ratio at which the dominant mode wins
    prune_log_ratio: float = 30.0          # a mode this far behind is dropped at once
    runner_up_probation: int = 30          # FOAs the runner-up is still tested after resolving
    tracking_max_position_std: float = 10.0  # [m] above this horizontal std the status stays INITIALIZING
    consistency_window: int = 20           # FOAs in the NIS consistency monitor
    consistency_probability: float = 0.999  # chi-square band of the summed NIS
    consistency_reinit_after: int = 20     # FOAs the monitor may stay above its band before re-initialising
    batch_check_every: int = 10            # FOAs between batch checks of the track (0: never)
    batch_check_chi2: float = 25.0         # the recent batch fits this much better than the track: corrected
    batch_check_max_turn_rate: float = 0.005  # [rad/s] no batch check while the track has turned faster within its batch
    min_foa_spacing: float = 0.25          # FOAs closer than this fraction of the ping interval: rate-limited
    max_position_std: float = 1000.0       # [m] an estimate less certain than this is not published
    max_jump: float = 1000.0               # [m] beyond max speed x time: a jump, not published
    prior_mean: Optional[Tuple[float, ...]] = None        # optional (6,) prior
    prior_covariance: Optional[Tuple[float, ...]] = None  # diagonal (6,) of the prior
    min_variance: float = 1e-12
    model_delay: bool = True               # the ping was emitted l / c0 before its reception
    # Motion model of the filter phase (foa_estimator.imm): "cv", one constant-velocity model
    # with accel_noise_variance; "imm", an interacting multiple model of the models below (each
    # FOA: mixing, per-model predict + depth + FOA update through the method's updater, model
    # probabilities from the FOA likelihoods, moment-matched output). The initial batch fit
    # keeps accel_noise_variance.
    motion_model: str = "imm"
    # The models: a leg under speed/heading control (constant velocity, 1e-5 m^2/s^4: 3 mm/s^2),
    # a left and a right coordinated turn that estimate their turn rate (1e-4 m^2/s^4 for speed
    # changes in the turn), and a manoeuvre that is neither (constant velocity, 1e-2 m^2/s^4:
    # 0.1 m/s^2, a speed change or a turn the turn models have not yet caught). Measured:
    # benchmarks/bench_turning_scenarios.py (24 randomised turning AUVs: 3-sigma coverage 0.69,
    # median RMSE 6.2 m; one turn model 0.68 / 7.1 m; the two constant-velocity models alone
    # 0.33 / 75.6 m) and benchmarks/bench_manoeuvre.py (closed loop, case4: RMSE 12.2 m against
    # 29.7 m with one turn model and 58.9 m with the two CV models).
    imm_model_names: Tuple[str, ...] = ("cv_steady", "turn_left", "turn_right", "cv_manoeuvre", "cv_heading")
    # sigma_u_a^2 of each model [m^2/s^4] (across its course where imm_along_accel_noise_variances
    # differs).
    imm_accel_noise_variances: Tuple[float, ...] = (1e-5, 1e-4, 1e-4, 1e-2, 1e-2)
    # Mean time the AUV stays in each model [s] (a continuous-time Markov chain: over an
    # elapsed dt a model is kept with probability exp(-dt / sojourn), left to the others evenly;
    # per second of elapsed time, so the ping interval and gaps need no assumption). Survey
    # legs last minutes, a 90 deg turn at 0.02-0.05 rad/s 30-80 s.
    imm_mean_sojourn: Tuple[float, ...] = (100.0, 40.0, 40.0, 40.0, 40.0)
    # sigma_u_a^2 of each model along its horizontal course and vertically [m^2/s^4], <= its
    # imm_accel_noise_variances entry, which then acts across the course alone (a heading
    # change at constant speed; foa_model.compiled.cv_predict_heading); 0 (or equal to it):
    # that model isotropic, so lowering a model's imm_accel_noise_variances entry needs no
    # change here; () (the Python API only) every model isotropic. cv_heading: an AUV turns at constant speed, and from a USV that
    # trails it the FOA sees its speed, not its heading: the isotropic manoeuvre model predicts
    # the FOA more broadly than the data need, its likelihood loses to the steady model's through
    # a turn it cannot see, and the steady model's confident course hid 2 m/s velocity errors
    # (closed loop case 4, seed 121, 30-42 s: the line of sight within 20 deg of the course).
    # With cv_heading (README, known limits: benchmarks/bench_manoeuvre.py --variants
    # imm,imm_isotropic, seeds 100-115, 1800 s) fewer long runs of the gentle-turn cases fail
    # the NEES test; the turns a trailing USV cannot see (case 4) are not cured.
    imm_along_accel_noise_variances: Tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 1e-5)
    # Turn-rate noise of each model [rad^2/s^3]: 0 a constant-velocity model; > 0 a
    # nearly-coordinated-turn model that estimates the AUV's turn rate w (a random walk with
    # this variance per second; foa_model.compiled.ct_predict). 5e-6: w drifts by ~0.004
    # rad/s over a 3 s ping interval. w is weakly observable from FOA alone: a looser w (1e-5
    # with a 0.03 rad/s prior std) explains a straight AUV seen from a circling USV as a turn
    # (tests/test_estimator_foreign.py, circle #41); a tighter one (2e-6, 0.015 rad/s) loses a
    # straight weave (#40).
    imm_turn_rate_noises: Tuple[float, ...] = (0.0, 5e-6, 5e-6, 0.0, 0.0)
    # [rad/s] the turn rate each turn model starts a turn from (what a constant-velocity model
    # hands it at mixing: this +- imm_turn_rate_prior_std; ignored for constant-velocity models).
    # Survey AUVs turn at 0.01-0.05 rad/s either way.
    imm_turn_rate_prior_means: Tuple[float, ...] = (0.0, 0.03, -0.03, 0.0, 0.0)
    imm_turn_rate_prior_std: float = 0.02

    def validate(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.motion_model not in MOTION_MODELS:
            raise ValueError(f"motion_model must be one of {MOTION_MODELS}, got {self.motion_model!r}")
        if self.motion_model == "imm":
            m = len(self.imm_accel_noise_variances)
            lengths = [len(getattr(self, k)) for k in ("imm_mean_sojourn", "imm_model_names", "imm_turn_rate_noises",
                                                         "imm_turn_rate_prior_means")]
            if m < 1 or any(n != m for n in lengths):
                raise ValueError("imm_accel_noise_variances, imm_mean_sojourn, imm_model_names, imm_turn_rate_noises "
                                 f"and imm_turn_rate_prior_means need one entry per model (got {m}, "
                                 f"{', '.join(map(str, lengths))})")
            names = list(self.imm_model_names)
            if not all(isinstance(n, str) and n.strip() for n in names) or len(set(names)) != len(names):
                # (each name keys AuvStateEstimate.model_probabilities and /diagnostics' model_probability.<name>)
                raise ValueError(f"imm_model_names must be distinct, non-empty names, got {names}")
            if not all(math.isfinite(w) and abs(w) <= 1.0 for w in self.imm_turn_rate_prior_means):
                raise ValueError("imm_turn_rate_prior_means must be finite, within +-1 rad/s")
            if not all(math.isfinite(q) and q >= 0 for q in self.imm_turn_rate_noises):
                raise ValueError("imm_turn_rate_noises must be finite and >= 0")
            if not (math.isfinite(self.imm_turn_rate_prior_std) and self.imm_turn_rate_prior_std > 0):
                raise ValueError("imm_turn_rate_prior_std must be > 0")
            if not all(q > 0 for q in self.imm_accel_noise_variances) or not all(
                    t > 0 for t in self.imm_mean_sojourn):
                raise ValueError("imm_accel_noise_variances and imm_mean_sojourn must be > 0")
            along = self.imm_along_accel_noise_variances
            if along and (len(along) != m or not all(
                    math.isfinite(q) and 0 <= q <= a for q, a in zip(along, self.imm_accel_noise_variances))):
                raise ValueError(f"imm_along_accel_noise_variances needs one entry per model ({m}), each >= 0 and <= "
                                 "its imm_accel_noise_variances entry, which then acts across the course (0: that "
                                 f"model isotropic), got {list(along)} for imm_accel_noise_variances "
                                 f"{list(self.imm_accel_noise_variances)}")
        if self.window_size < 6:
            raise ValueError(f"window_size must be >= 6 (6 unknowns), got {self.window_size}")
        for name in ("sound_speed", "search_radius", "search_grid_step", "covariance_inflation",
                     "init_covariance_inflation", "max_position_std", "max_jump", "tracking_max_position_std",
                     "degraded_missed_pings", "lost_missed_pings"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("max_hypotheses", "consistency_window", "iterations", "init_retry_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("init_turn_rate_std", "init_turn_chi2"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {getattr(self, name)}")
        if math.isnan(self.init_max_nonlinearity):
            raise ValueError("init_max_nonlinearity must be a number")
        if self.init_max_measurements < self.window_size:
            raise ValueError("init_max_measurements must be >= window_size")
        if not 0 < self.gate_probability < 1:
            raise ValueError("gate_probability must be in (0, 1)")
        if not 0 < self.consistency_probability < 1:
            raise ValueError("consistency_probability must be in (0, 1)")
        if (self.prior_mean is None) != (self.prior_covariance is None):
            raise ValueError("prior_mean and prior_covariance go together")
        if self.prior_mean is not None and (len(self.prior_mean) != 6 or len(self.prior_covariance) != 6
                                            or min(self.prior_covariance) <= 0):
            raise ValueError("prior needs 6 means and 6 positive variances")

    @property
    def init_accel_variance(self) -> float:
        return self.accel_noise_variance if self.init_accel_noise_variance is None else self.init_accel_noise_variance
