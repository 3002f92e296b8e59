# 3D keypoints of one machine in the camera frame (Human3.6M-like; Appendix A "Y3d").
# Keypoints, in this order: cabin (boom foot pin; KUKA: A2 axis), boom_stick (KUKA: A3),
# stick_bucket (KUKA: A5), bucket_tip (middle of the cutting edge).
std_msgs/Header header    # stamp: the image's; frame_id: the camera optical frame (z forward, x right, y down)
string[] names            # keypoint names, in the order above
float64[] u               # px, image column of the projection (Y3d X)
float64[] v               # px, image row of the projection (Y3d Y)
float64[] x               # m, camera optical frame
float64[] y               # m, camera optical frame
float64[] z               # m, camera optical frame: the depth along the optical axis (Y3d Z)
bool is_validation        # true: validation/test split
uint32 run                # collection run (camera pose)
float64[] score           # per keypoint confidence, ~1 sure, 0 missing (estimates: heatmap peak / filter; annotations: 1 if it projects)
