# Message accounting of one twin run, written once at its end (counts unless stated).
std_msgs/Header header          # stamp: end of the run, ns on the log clock; frame_id: transport
string transport                # mqtt | ads
string peer                     # physical (simulated robot) | virtual (VtoV) | none (real robot/PLC)
int64 commands_sent             # commands the bridge sent (after the limit check)
int64 commands_not_accepted     # of those, frames the transport could not take (link down): lost
int64 commands_received         # command frames the physical side received (-1: unknown, real PLC)
int64 malformed_command         # command frames the physical side could not decode; never applied
int64 refused_command           # decoded commands outside the joint limits; never applied
int64 states_sent               # state frames the physical side produced (-1: unknown)
int64 states_received           # distinct state frames the bridge received
int64 malformed_state           # state frames the bridge could not decode; never applied
int64 reconnects_virtual        # MQTT reconnects of the bridge
int64 reconnects_physical       # MQTT reconnects of the physical side
int64 pca_triggers              # steps on which Algorithm 5 held the virtual pose
bool state_sampled              # true for ADS: the state is a polled PLC variable; unseen states were overwritten, not lost
