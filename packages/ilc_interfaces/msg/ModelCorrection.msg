# One learning step of the ILC learner: the correction alpha(s) learned from one run and, in
# hybrid mode, the parameters identified after the same run. Published on ilc/model_correction
# (reliable, transient local, depth 1).

std_msgs/Header header       # stamp: when it was learned (frame_id unused)
int32 iteration              # the run it was learned from (-1: none, the zero correction)
string[] joint_names         # model joint order of alpha's columns and the per-joint parameters (n)

# alpha(s): joint torque correction on the path coordinate, linear between samples.
float64[] s                  # path coordinates in [0, 1], strictly increasing (M >= 2)
float64[] alpha              # M x n, row-major (alpha[k * n + j]: sample k, joint j), N m

# Identification (hybrid mode). When identified is false, payload_body is empty and the
# parameters are zeros of the sizes below: no float64[] of this message is ever empty (Fast CDR
# pads an empty float64[] to 8 bytes where other CDR readers, e.g. rosbags, do not).
bool identified              # true: the fields below hold an identification of the same run
string payload_body          # pinocchio frame the payload parameters are expressed in
float64[] payload            # 10 inertial parameters in that frame: m (kg), m c (kg m, 3),
                             # I about the frame origin (kg m^2: xx, xy, yy, xz, yz, zz)
float64[] coulomb            # n, extra Coulomb friction, N m (times sign of the joint velocity)
float64[] viscous            # n, extra viscous friction, N m s/rad
float64[] armature           # n, extra rotor inertia, kg m^2
