# Transmission time of one frame across the digital-twin bridge (cbtools twin run).
# All times are on the log clock (the run's monotonic clock, offset to wall time at start).
std_msgs/Header header   # stamp: received_ns; frame_id: transport (mqtt | ads)
uint64 seq               # sequence number of the frame (roundtrip: the command's), count
int64 sent_ns            # when the sender sent the frame, ns
int64 received_ns        # when the receiver had it (roundtrip: when the acknowledging state arrived), ns
string direction         # command: virtual -> physical, one way | state: physical -> virtual, one way | roundtrip: command sent -> first state acknowledging it
