# Meaning of the label ids in a segmentation image (sensor_msgs/Image mono8, one id per pixel).
string machine            # the rig rendered: excavator | kuka-bucket
uint8[] ids               # label id as stored in the image; 0 = background (nothing rendered)
string[] names            # TF frame of the machine link for machine labels, else the object kind
string[] parts            # cabin | boom | stick | bucket for the bodies carrying those IMUs, "machine" for other machine links, else the object kind (ground, mound, truck, distractor, camera_arm, background)
