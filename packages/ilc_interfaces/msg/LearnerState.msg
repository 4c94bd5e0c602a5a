# The ILC learner's state file (learner.state_file): what a restarted learner goes on from.

ModelCorrection correction             # the newest learning step this learner knows
# Hybrid mode: the identification's accumulated normal equations (all runs so far, the newest
# ones apart; ilc_ros_common.conversions.normal_equations_to_msg). Empty layout in alpha mode.
std_msgs/Float64MultiArray equations
