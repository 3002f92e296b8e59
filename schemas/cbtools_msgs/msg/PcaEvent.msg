# One decision of the pose checking algorithm (Algorithm 5) that changed the plan, or a silence.
std_msgs/Header header   # stamp: when the check ran, ns on the log clock; frame_id: "world"
string event             # trigger (|virtual - physical| > threshold: hold theta_virtual) | replan (resumed, plan re-timed) | silence | silence_end
uint32 step              # index of the plan waypoint the virtual robot holds, count
string joint             # joint with the largest difference relative to its threshold ("" for silence events)
float64 diff             # that |virtual - physical|, rad (A1..A6) or m (E1); 0 for silence events
float64 threshold        # threshold it was compared with, rad or m (silence events: the silence timeout, s)
int64 duration_ns        # replan: how long the hold lasted; silence_end: how long the silence lasted; else 0; ns
