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
