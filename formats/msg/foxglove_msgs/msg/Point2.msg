# Foxglove schema foxglove_msgs/msg/Point2: a point in 2-D image coordinates (pixels).
float64 x
float64 y
