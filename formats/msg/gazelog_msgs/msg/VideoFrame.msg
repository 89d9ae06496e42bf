# gazelog dataset format v1: video_frame stream (frame index of a video (images in the session's video MCAP)).
# One frame of a video: its index in the source video and its size.
# header.stamp is the synchronised time (ns since the Unix epoch); header.frame_id is the stream's frame.
std_msgs/Header header
# The sample's time on the device's own clock, in ns.
int64 t_device_ns
int64 frame_index
int64 width_px  # [px]
int64 height_px  # [px]
