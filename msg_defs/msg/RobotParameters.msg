# Full robot description and uncertainty model of a cable-driven parallel
# robot. Replaces the node's description at run time; validated as a whole.
#
# Units: SI (m, kg, N, Pa). Anchors are in the world frame (REP-103, z up),
# attachments in the platform frame.

std_msgs/Header header
string name                    # robot name, e.g. "merlet2019_planar"
bool planar                    # true: planar (x, z, theta); false: spatial (6 dof)
float64 gravity                # gravitational acceleration (m/s^2), acting along -z
float64 platform_mass          # platform mass (kg)
string[] cable_names           # one per cable; the order of every per-cable array below
float64[] anchors              # exit points A, flattened: [x,z] per cable (planar) or [x,y,z] (spatial), world frame (m)
float64[] attachments          # attachment points B, flattened like anchors, platform frame (m)
float64[] diameters            # cable diameters (m)
float64[] linear_densities     # cable mass per unit length (kg/m)
float64[] young_moduli         # nominal Young moduli (Pa)
float64[] young_modulus_lower  # lower end of the Young modulus range (Pa)
float64[] young_modulus_upper  # upper end of the Young modulus range (Pa)
float64[] length_tolerances    # rest length uncertainty, +- (m)
float64[] mass_range               # [lower, upper] platform mass with payload (kg), holding platform_mass; empty: certain
float64[] external_force_lower     # external force at the platform's centre C (N, world frame): [x, z] planar, [x, y, z] spatial; empty: none
float64[] external_force_upper     # upper ends, like external_force_lower (the nominal is the midpoint)
float64[] external_moment_lower    # external moment (N m, world frame): [about y] planar, [x, y, z] spatial; empty: none
float64[] external_moment_upper    # upper ends, like external_moment_lower (the nominal is the midpoint)
float64[] anchor_tolerances        # +- (m) on the anchors A (world frame): empty (0), one value for every coordinate, or 2 (planar) / 3 (spatial) per cable, flattened
float64[] attachment_tolerances    # +- (m) on the attachments B (platform frame), like anchor_tolerances
float64[] center_of_mass_tolerance # +- (m) on the centre of mass (platform frame): empty (0), one value, or 2 (planar) / 3 (spatial)
float64 alpha                  # accuracy of the certified bounds (m, rad)
