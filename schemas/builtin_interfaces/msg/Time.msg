# Time in seconds and nanoseconds since the epoch of the clock that took it.
int32 sec
uint32 nanosec
