# State of a set of joints: position (rad or m), velocity (rad/s or m/s), effort (Nm or N).
std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
