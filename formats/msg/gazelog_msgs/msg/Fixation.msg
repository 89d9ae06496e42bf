# gazelog dataset format v1: fixation stream (fixation interval).
# A fixation interval with its mean gaze position (3-D fields in the scene-camera optical frame).
# header.stamp is the synchronised time (ns since the Unix epoch); header.frame_id is the stream's frame.
std_msgs/Header header
# The sample's time on the device's own clock, in ns.
int64 t_device_ns
int64 duration_ns  # [ns]
float64 confidence
float64 norm_x
float64 norm_y
float64 dispersion_deg  # [deg]
float64 point_x_m  # [m]
float64 point_y_m  # [m]
float64 point_z_m  # [m]
