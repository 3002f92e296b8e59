# Table 3.3: one demonstration set translated into one target scene's context (cbtools
# translate), on /translation/result. The tile's final position is read back from the last
# translated frame (colour segmentation, back-projected onto the installation plane); success =
# its non-overlap with the target cell is at most threshold_cm2 (§3.6.2: 0.5 cm x 60 cm = 30 cm^2).
std_msgs/Header header        # stamp: the result's place on the translation clock; frame_id: world
string scene                  # the scene's name (/scene/<k>/info)
string view                   # iso | bottom
string source                 # mean (the mean over demonstrations, Eq 3.9) or a demonstration's name (translated singly)
bool success                  # true: the translated tile ends in the target cell within the threshold
float64 non_overlap_cm2       # cm^2, area of the read-back tile outside the target cell (NaN: no tile found)
float64 threshold_cm2         # cm^2, the success threshold used
geometry_msgs/Point tile      # m, world: the read-back final tile centre (NaN where none was found)
int32[2] target_cell          # grid cell (ix, iy) of the scene's target
uint32 phase                  # the scene's phase (1 or 2)
