# One point of the occlusion protocol of §2.6.3 (16 points per repeat): 1-3 and 7-9 clear,
# 4-6 IMU data missing, 10-12 bucket covered by a mean-colour rectangle, 13-16 both.
std_msgs/Header header    # stamp: the trigger instant of the point's image; frame_id: camera optical frame
uint32 run                # repeat (collection run, one camera pose)
uint32 point              # protocol point, 1..16
bool imu_missing          # IMU messages of every IMU removed in [imu_gap_start, imu_gap_end]
bool image_occluded       # the bucket area of the image is covered by rect
int32[4] rect             # px, covered rectangle x_min, y_min, x_max, y_max (inclusive); -1s if none
uint8[3] fill             # RGB of the rectangle: the mean colour of all input images
builtin_interfaces/Time imu_gap_start   # start of the removed IMU window (0 if imu_missing is false)
builtin_interfaces/Time imu_gap_end     # end of the removed IMU window (0 if imu_missing is false)
