# gazelog dataset format v1: gaze_ray stream (gaze ray (origin, unit direction) in a 3-D frame).
# A gaze ray (origin and unit direction) in the stream's 3-D frame.
# header.stamp is the synchronised time (ns since the Unix epoch); header.frame_id is the stream's frame.
std_msgs/Header header
# The sample's time on the device's own clock, in ns.
int64 t_device_ns
float64 confidence
float64 origin_x_m  # [m]
float64 origin_y_m  # [m]
float64 origin_z_m  # [m]
float64 direction_x
float64 direction_y
float64 direction_z
