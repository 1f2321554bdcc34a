# A solved command (topic /slew/solutions, transient-local): the command of
# eq. 3.1 of Tuttle's thesis,
#   u(t) = sum_j amplitudes[j] 1(t - switch_times[j])
#        + 1(t - t_n) sum_k Re(c_k tau^p_k / p_k! exp(z_k tau)),  tau = t - t_n,
# with t_n = switch_times[last]. Complex tail terms are listed in conjugate pairs.

string command_id

# The command kind, spelt as `slew solve --kind` spells it ("time-optimal", "robust:1,2",
# "tail:6", "zvd", "ei", "staircase", "step", ...). Shapers and the step are steps only.
string method

float64[] switch_times
float64[] amplitudes

float64[] tail_zeros_re
float64[] tail_zeros_im
float64[] tail_coefficients_re
float64[] tail_coefficients_im
uint32[] tail_powers

float64 final_value
float64 arrival_time

# "optimal", "not_optimal" or "not_applicable".
string pmp
float64 max_residual
float64 peak_command
float64 solve_time_us
string[] notes

# Polynomial pieces (a smooth command), added to the sum above: piece i is
#   sum_k c_k (t - piece_starts[i])^k   on   piece_starts[i] <= t < piece_ends[i],
# its coefficients c_0, c_1, ... the next piece_sizes[i] values of piece_coefficients.
float64[] piece_starts
float64[] piece_ends
uint32[] piece_sizes
float64[] piece_coefficients
