# gazelog dataset format v1: label stream (gaze-cue label of a world-video frame).
# A gaze-cue label of a world-video frame (or of a gaze sample), from one label source.
# header.stamp is the synchronised time (ns since the Unix epoch); header.frame_id is the stream's frame.
std_msgs/Header header
# The sample's time on the device's own clock, in ns.
int64 t_device_ns
int64 frame_index
string cue
string source
string annotator
int64 revision
float64 score
float64 angle_deg  # [deg]
