# Foxglove schema foxglove_msgs/msg/CircleAnnotation: a circle on a 2-D image.
# Position in pixels; the origin is the top-left corner of the top-left pixel.
builtin_interfaces/Time timestamp
foxglove_msgs/Point2 position
float64 diameter
float64 thickness
foxglove_msgs/Color fill_color
foxglove_msgs/Color outline_color
