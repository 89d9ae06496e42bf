# gazelog dataset format v1: pupil stream (pupil datum of one eye camera).
# One eye camera's pupil datum (2-D detection merged with the 3-D model where present).
# header.stamp is the synchronised time (ns since the Unix epoch); header.frame_id is the stream's frame.
std_msgs/Header header
# The sample's time on the device's own clock, in ns.
int64 t_device_ns
int64 eye_id
float64 confidence
float64 norm_x
float64 norm_y
float64 diameter_px  # [px]
float64 diameter_3d_mm  # [mm]
float64 model_confidence
float64 theta_rad  # [rad]
float64 phi_rad  # [rad]
float64 circle_normal_x
float64 circle_normal_y
float64 circle_normal_z
