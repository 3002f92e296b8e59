# One executed trial of a reproduced ceiling-tile installation (cbtools evaluate), on
# /trials/<method>/result. Success = no tile-grid / tile-obstacle contact during the motion
# (setting the tile down on its own flanges excepted) and the released tile resting in the
# target cell with non_overlap_cm3 <= threshold_cm3 (§3.6.3: 0.5 cm x 60 cm x 1 cm = 30 cm^3).
std_msgs/Header header        # stamp: the trial's place on the evaluation clock; frame_id: world
string method                 # gc | gco1 | gco | gct | gcot (or the label given to evaluate)
uint32 trial                  # trial index within the method, from 0
bool success                  # true: the installation succeeded
string failure_reason         # "" on success, else collision | threshold | unreachable
string collided_with          # the first scene box the tile touched (bar_x3, duct_3_2, deck), "" if none
float64 non_overlap_cm3       # cm^3, volume of the resting tile outside the target tile volume (NaN if not executed)
float64 threshold_cm3         # cm^3, the success threshold used
float64 min_clearance_m       # m, smallest tile-to-scene distance during the motion, landing excluded (negative: penetration)
geometry_msgs/Point start     # m, world: the tile's start position
geometry_msgs/Point target    # m, world: the centre of the tile resting in the target cell
int32[2] target_cell          # grid cell (ix, iy) of the target
uint32 n_waypoints            # waypoints executed
uint32 n_unreachable          # waypoints the IK could not reach (> 0 means failure_reason unreachable)
bool refined                  # a human refinement demonstration was added before reproducing
