# Estimate of the AUV's 3-D position and velocity, made at the USV from FOA, depth and GPS.
# Not ground truth, and not a pose: no orientation is estimated.
# header.stamp: the time the estimate refers to (the reception stamp of the newest FOA used).
# header.frame_id: "enu", the local tangent plane at the node's `datum` (x east, y north, z up);
# the AUV's z is -depth.

std_msgs/Header header

# Status values for `status`.
uint8 STATUS_INITIALIZING = 0   # not enough measurements yet, or initial search running
uint8 STATUS_TRACKING = 1       # estimate from a full window, innovations consistent
uint8 STATUS_DEGRADED = 2       # estimate propagated or partly observed (gap, rejections, ambiguity)
uint8 STATUS_LOST = 3           # estimate no longer trustworthy; re-initialising. position,
                                # velocity and covariance are then those of the last good
                                # estimate (not propagated); with no good estimate yet, none
                                # is published. Never a position that failed the output checks.
                                # header.stamp is then the time of the FOA at which the track
                                # was lost (stamps stay in order), not the time that state
                                # refers to: that is the stamp of the last message with another
                                # status (to predict it forward, start from that stamp).
uint8 status
string reason                   # why the status is what it is (empty when tracking)

string method                   # estimator that produced this, e.g. "rolling_sequential_ekf"

geometry_msgs/Point position    # [m], enu
geometry_msgs/Vector3 velocity  # [m/s], enu

# Covariance of [x y z vx vy vz], row-major 6x6 [m^2, m^2/s, m^2/s^2].
# An entry of -1 in covariance[0] means "unknown" (only while STATUS_INITIALIZING).
float64[36] covariance

# Cramer-Rao lower bound of the current window: diagonal of the inverse Fisher information of
# the N FOA measurements plus depth, order [x y z vx vy vz] [m^2, m^2/s^2].
# All entries -1 when the window is unobservable (singular or ill-conditioned FIM).
float64[6] crlb

uint32 num_foa_used             # FOA measurements in the window behind this estimate
uint32 num_depth_used           # depth reports used in this update
float64 normalized_innovation_squared  # NIS of the newest FOA innovation [-]; NaN if none

# Ambiguity: the track carries every mode the measurements cannot yet tell apart (e.g. the
# mirror solutions of a symmetric geometry). The published state is the dominant mode; while
# ambiguous its covariance includes the modes' spread.
uint32 hypotheses               # modes carried (1: unambiguous)
float64 dominant_weight         # normalised likelihood weight of the published mode [0, 1]
uint32 track_id                 # increments at every (re-)initialisation

# Motion models (parameter motion_model): the names of the models of the published mode and
# their probabilities, in the same order, summing to 1. motion_model "cv": ["cv"], [1.0];
# "imm" (interacting multiple model, by default ["cv_steady", "turn_left", "turn_right", "cv_manoeuvre",
# "cv_heading"]): the probability of
# each model after this FOA (its start probabilities while the track is still initialising).
# Both empty when the estimate carries no track (status LOST after the track was dropped).
string[] model_names
float64[] model_probabilities

# Turn rate of the AUV's horizontal velocity [rad/s], counter-clockwise (seen from above)
# positive: the probability-weighted turn rate of the published mode's motion models
# (coordinated-turn models carry a rate, constant-velocity models 0). 0 with motion_model "cv".
# A planner predicting the AUV over its horizon turns the velocity at this rate.
float64 turn_rate
