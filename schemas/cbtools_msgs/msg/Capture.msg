# One trigger of the collection rig: the camera fired and every truth was sampled at this
# instant (§2.5.2: one controller triggers both robots).
std_msgs/Header header    # stamp: trigger instant (same as the image's); frame_id: camera optical frame
uint32 run                # collection run = camera pose (a "repeat" in the occlusion protocol)
uint32 trigger            # trigger point within the run, from 0
string task               # what the machine was doing: dig | swing | unload ("" if unknown)
string camera_mode        # stationary | drone45 | drone70 | drone90 | arm | user | import
float64[6] cam_pose       # Appendix A camPose of camera_link: X, Y, Z (m, world) and yaw, pitch, roll (rad, ZYX, REP 103 body axes)
string image_name         # name of the image in exported annotation files (or the imported file)
