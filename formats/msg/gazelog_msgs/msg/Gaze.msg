# gazelog dataset format v1: gaze stream (head-mounted eye-tracker gaze in the scene camera).
# A head-mounted eye tracker's gaze sample. ``norm_x``/``norm_y`` are normalised scene-camera image coordinates (origin bottom-left, as Pupil writes them). The 3-D fields are in the scene camera's optical frame (x right, y down, z forward), in metres; NaN where the source has no 3-D gaze. ``eyes`` is a bit mask of the eyes that contributed (1 = eye0, 2 = eye1, 3 = both, 0 = unknown).
# header.stamp is the synchronised time (ns since the Unix epoch); header.frame_id is the stream's frame.
std_msgs/Header header
# The sample's time on the device's own clock, in ns.
int64 t_device_ns
float64 confidence
float64 norm_x
float64 norm_y
float64 point_x_m  # [m]
float64 point_y_m  # [m]
float64 point_z_m  # [m]
float64 eye0_center_x_m  # [m]
float64 eye0_center_y_m  # [m]
float64 eye0_center_z_m  # [m]
float64 eye0_normal_x
float64 eye0_normal_y
float64 eye0_normal_z
float64 eye1_center_x_m  # [m]
float64 eye1_center_y_m  # [m]
float64 eye1_center_z_m  # [m]
float64 eye1_normal_x
float64 eye1_normal_y
float64 eye1_normal_z
int64 eyes
