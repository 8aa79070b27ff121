# Cable tension ranges over the uncertainty set, for the same sample as the
# matching PoseErrorBounds (same header stamp). Units: newtons (N).
# "winch" is the tension at the cable exit point A on the frame, "platform"
# the tension at the attachment point B on the platform.

# Values of `status`.
uint8 OK=0             # ranges computed; certified tells whether they are proved
uint8 ESTIMATE=1       # fast step-1 estimate only, certified result may follow
uint8 NOT_CERTIFIED=2  # step 2 ran but could not prove the ranges
uint8 FAILED=3         # no result; see message

std_msgs/Header header         # stamp of the analysed cable-length sample
string[] cable_names           # cable names, in the order of the arrays below
float64[] winch_nominal        # tension at A at the nominal pose (N)
float64[] winch_min            # guaranteed lower bound of the tension at A (N)
float64[] winch_max            # guaranteed upper bound of the tension at A (N)
float64[] platform_nominal     # tension at B at the nominal pose (N)
float64[] platform_min         # guaranteed lower bound of the tension at B (N)
float64[] platform_max         # guaranteed upper bound of the tension at B (N)
bool certified                 # true only when the ranges are proved
uint8 status                   # one of the constants above
string message                 # human-readable reason when status is not OK
