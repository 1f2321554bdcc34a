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
