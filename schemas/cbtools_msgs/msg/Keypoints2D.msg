# 2D keypoints of one machine in one image (MPII-like; Appendix A "joint_self", "objpos",
# "scale_provided", "isValidation").
# Keypoints, in this order: cabin (the boom foot pin, where boom meets cabin; KUKA rig: A2
# axis), boom_stick (boom-stick pin; KUKA: A3), stick_bucket (stick-bucket pin; KUKA: A5),
# bucket_tip (middle of the bucket's cutting edge). Each is also a TF frame of that name.
std_msgs/Header header    # stamp: the image's; frame_id: the camera optical frame
string[] names            # keypoint names, in the order above
float64[] x               # px, image column; 0 = centre of the left-most pixel; NaN if behind the camera
float64[] y               # px, image row; 0 = centre of the top row; NaN if behind the camera
uint8[] visibility        # per keypoint: 0 outside the image, 1 occluded, 2 visible (from the rendered segmentation and depth)
float64[4] bbox           # px, machine bounding box: x_top_left, y_top_left, x_bottom_right, y_bottom_right (pixel centres, inclusive); NaN if none
float64[2] objpos         # px, centre of bbox (x, y)
float64 scale             # bbox height in px / 200 (MPII scale_provided)
bool is_validation        # true: validation/test split, false: training split
uint32 run                # collection run (camera pose) the image belongs to
string image_name         # image file name in the exported annotation files
string image_topic        # topic of the image annotated (same log time), e.g. /camera/image_raw
float64[] score           # per keypoint confidence, ~1 sure, 0 missing (estimates: heatmap peak / filter; annotations: 1 if it projects)
