# Foxglove schema foxglove_msgs/msg/ImageAnnotations: annotations drawn over an image with the same timestamp.
foxglove_msgs/CircleAnnotation[] circles
foxglove_msgs/PointsAnnotation[] points
foxglove_msgs/TextAnnotation[] texts
