# State of the USV trajectory planner after one planning step (eqs. 17-22 of the method).
# header.stamp: the time of the planning step (stamp of the estimate it planned from).
# header.frame_id: "enu" (frame of planned_path).

std_msgs/Header header

# Trajectory modes for `mode`.
string MODE_OPTIMIZED = "optimized"
string MODE_STRAIGHT = "straight"
string MODE_LINEAR_FOLLOW = "linear_follow"
string MODE_SIN_FOLLOW_1 = "sin_follow_1"
string MODE_SIN_FOLLOW_2 = "sin_follow_2"
string MODE_SIN_FOLLOW_3 = "sin_follow_3"
string MODE_SAFE_PATTERN = "safe_pattern"
string mode                      # the mode that produced the command this step
string reason                    # why the mode was chosen (e.g. "estimate not tracking")

float64 cost_f1                  # observability term, raw: sum over horizon of sum sqrt(CRLB) [m, m/s] (cost crlb) or of the predicted posterior position std [m] (cost posterior)
float64 cost_f2                  # tracking term d1 + d2 summed over horizon [m]
float64 cost_f3                  # heading term |theta_v| summed over horizon [rad]
float64 cost_total               # alpha1 F1' + alpha2 F2' + alpha3 F3' [-]: the terms as the planner scales them (parameter normalise, docs/planner.md); F1..F3 above stay raw

float64 solve_time               # wall time of the optimisation [s]
uint32 iterations                # optimiser iterations run
uint32 evaluations               # cost evaluations (particles x iterations)

float64[] planned_speed          # planned USV speed for each horizon step [m/s]
float64[] planned_turn_rate      # planned turn rate for each horizon step [rad/s, CCW positive]
geometry_msgs/Point[] planned_path  # predicted USV positions over the horizon [m, enu]
