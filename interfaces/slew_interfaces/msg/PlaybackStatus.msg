# State of the playback node (topic /slew/status).

uint8 STATE_IDLE=0
uint8 STATE_PLAYING=1
uint8 STATE_DONE=2
uint8 STATE_ABORTED=3

# When this status was published (system clock).
builtin_interfaces/Time stamp

# The command this status is about (empty when idle and nothing played yet).
string command_id

# One of the STATE_* constants.
uint8 state

# Fraction of the move played, 0..1 (elapsed / arrival time; 1 once past arrival).
float64 progress

# Ticks of this command published on /gimbal/commands.
uint64 ticks_sent

# Ticks published later than the configured lateness threshold.
uint64 ticks_late

# Ticks not published because their deadline had passed by more than one period.
uint64 ticks_skipped

# Ticks whose publish was refused (send window full; never waited for).
uint64 ticks_failed

# Largest wake-up lateness of this command so far, in microseconds.
float64 max_lateness_us

# Deadline of tick 0 (system clock).
builtin_interfaces/Time start_time

# Number of Play requests waiting behind this one.
uint32 queued

# Human-readable detail (why aborted or rejected), empty otherwise.
string message
