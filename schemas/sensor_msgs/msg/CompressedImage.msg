# A compressed image; format is "jpeg" or "png".
std_msgs/Header header
string format
uint8[] data
