# Foxglove schema foxglove_msgs/msg/TextAnnotation: text on a 2-D image.
builtin_interfaces/Time timestamp
foxglove_msgs/Point2 position
string text
float64 font_size
foxglove_msgs/Color text_color
foxglove_msgs/Color background_color
