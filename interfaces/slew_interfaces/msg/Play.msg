# Request to play a command on /gimbal/commands (topic /slew/play).
#
# Either command_id names a command already solved by /slew/solve (and published on
# /slew/solutions), or command_id is empty and problem_toml carries a problem file
# (the same TOML as `slew solve`) that the playback node solves first.

# Id of a solved command; empty to solve problem_toml instead.
string command_id

# Problem file content (TOML); used only when command_id is empty.
string problem_toml

# How to build the command from problem_toml: "time_optimal" (or empty) or "step".
string method

# When tick 0 is due (ROS time, system clock); zero means as soon as possible.
builtin_interfaces/Time start_time

# How long to keep streaming the final value after the move's arrival time, in
# seconds; zero or negative means the node's configured default.
float64 hold_s

# One command per joint (issue 10). With `joints` empty the Play drives the playback's
# configured joint (`joints.driven`) with command_id / problem_toml above. Otherwise the Play
# is one move of joints[i] (names from the playback's `joints.names`, each at most once) with
# joint_command_ids[i] (a command solved by /slew/solve) or, where that is empty,
# joint_problems_toml[i] (a problem file the playback solves with `method`); each array has
# one entry per joint (or none), problem_toml above stays empty and command_id (optional)
# names the move in its /slew/status messages. Every axis starts on
# the same tick of the 500 Hz grid; a joint not named holds its setpoint.
string[] joints
string[] joint_command_ids
string[] joint_problems_toml

# Empty: every axis moves at its own limits. "arrival": every axis must be given by a problem;
# the slowest axis's arrival time T is kept and each faster axis is solved again at limits
# scaled by the factor (found by bisection, verified) that makes its command arrive at T too,
# so a multi-axis slew ends at one instant.
string sync
