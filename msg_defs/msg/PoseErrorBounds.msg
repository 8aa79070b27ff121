# Guaranteed bounds of the pose error of a cable-driven parallel robot with
# sagging cables, for one analysed sample of cable rest lengths.
#
# Units: metres (m), radians (rad), seconds (s). Poses are in the world frame
# (REP-103, right-handed, z up). Rotations are rotation vectors (rx, ry, rz).

# Values of `status`.
uint8 OK=0             # bounds computed; certified tells whether they are proved
uint8 ESTIMATE=1       # fast step-1 estimate only, certified result may follow
uint8 NOT_CERTIFIED=2  # step 2 ran but could not prove the bounds to alpha
uint8 FAILED=3         # no result; see message

std_msgs/Header header         # stamp of the analysed cable-length sample, frame_id = world frame
string[] dof_names             # "x","z","theta" (planar) or "x","y","z","rx","ry","rz" (spatial)
float64[] nominal_pose         # nominal pose X_n in dof order (m, rad)
float64[] lower                # guaranteed lower bound of X_r - X_n per dof (m, rad)
float64[] upper                # guaranteed upper bound of X_r - X_n per dof (m, rad)
string[] parameter_names       # the uncertain parameters, e.g. "E_cable_1", "L0_cable_3"
int8[] lower_codes             # sign code (+1/-1 per parameter) of the minimiser, row-major dof x parameter
int8[] upper_codes             # sign code of the maximiser, row-major dof x parameter
bool certified                 # true only when step 2 proved the bounds to alpha
float64 alpha                  # accuracy of the certified bounds (m, rad)
uint8 status                   # one of the constants above
string message                 # human-readable reason when status is not OK
float64 compute_time           # wall time of the analysis (s)
string redundancy_resolution   # how the inverse kinematics chose the lengths, if it ran
float64[] lengths              # analysed cable rest lengths L0 (m), in the order of cable_names
string[] cable_names           # cable names of the robot description
