# A generalized cylinder learned from aligned demonstrations (dissertation §3.5.1-3.5.3,
# Eq 3.11-3.19). n cross-sections, A boundary samples each, M demonstrations.
# Arrays of per-cross-section data are in cross-section order; flattened arrays are row-major.
std_msgs/Header header                              # stamp: the first aligned sample's time; frame_id: the demos' frame (e.g. world)
uint64 sample_period_ns                             # ns between consecutive cross-sections of the aligned time base
geometry_msgs/Point[] directrix                     # m, header frame: centre axis Gamma(s) = mean of the demos (Eq 3.12), n entries
geometry_msgs/Quaternion[] frames                   # header frame: world_R_section, columns [v normal, xi binormal, t tangent], proper, rotation-minimizing, n entries
float64[] angles                                    # rad, A boundary sample angles in each cross-section's (v, xi) plane
float64[] radii                                     # m, n*A: distance from Gamma(s) to the closed boundary spline at each angle
geometry_msgs/Point[] boundaries                    # m, header frame: n*A sampled boundary points G(r, s) (Eq 3.11)
float64[] areas                                     # m^2, n cross-section areas (Eq 3.16, with Green's 1/2)
uint32 insertion_index                              # cross-section of minimum area on the way through the installation plane (§3.5.2)
uint32[] critical_indices                           # cross-sections carrying a critical orientation (§3.5.3), ascending
geometry_msgs/Quaternion[] critical_orientations    # header frame: Eq 3.17-3.19 eigenvector average at each critical index
geometry_msgs/Quaternion[] mean_orientations        # header frame: the same average at every cross-section, n entries
geometry_msgs/Point plane_point                     # m, header frame: a point of the installation plane (the directrix end)
geometry_msgs/Vector3 plane_normal                  # unitless, header frame: unit normal of the installation plane
string[] demo_names                                 # the M demonstrations, in the order of demos
float64[] demos                                     # M*n*7 aligned demos: x, y, z (m, header frame), qx, qy, qz, qw
float64[] section_points                            # m, header frame, M*n*3: where each demo crosses each cross-section plane
string params_json                                  # the GC parameters it was built with (JSON: n_angles, windows, object_size m, plane_axis)
