# gazelog dataset format v1: trial stream (trial segment with action and condition).
# A trial segment of a study: what was done (action), under which condition, with what.
# header.stamp is the synchronised time (ns since the Unix epoch); header.frame_id is the stream's frame.
std_msgs/Header header
# The sample's time on the device's own clock, in ns.
int64 t_device_ns
int64 duration_ns  # [ns]
string trial_id
string action
string condition
string object_name
