# One scene of the visual LfD method (CTRL, §3.4): where the gripped tile starts and which grid
# cell it is to be installed in. On /video/<demo>/info (render-demos: the scene a demonstration
# video was rendered in) and /scene/<k>/info (make-scenes: a target scene for the learner).
std_msgs/Header header        # stamp: the scene's first frame; frame_id: world
string name                   # the demonstration's or scene's name (the <demo> / <k> of the topics)
uint8 phase                   # 0: a demonstration; 1: start near the demonstrated ones, demonstrated cell; 2: new start, never-demonstrated cell
geometry_msgs/Point start     # m, world: the tile centre's start position (tile level)
int32[2] target_cell          # grid cell (ix, iy) the tile is installed in
string cell                   # cell model: realistic | simple
string source                 # where the scene came from: "<file>: <topic>" of a given demonstration, "expert" or "make-scenes"
string[] views                # the camera viewpoints rendered (iso, bottom)
uint32 size                   # px, the side of the square images
