# gazelog dataset format v1: blink stream (blink interval).
# A blink interval.
# header.stamp is the synchronised time (ns since the Unix epoch); header.frame_id is the stream's frame.
std_msgs/Header header
# The sample's time on the device's own clock, in ns.
int64 t_device_ns
int64 duration_ns  # [ns]
float64 confidence
