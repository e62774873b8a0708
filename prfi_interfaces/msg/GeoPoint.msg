# A WGS-84 position, field for field as geographic_msgs/GeoPoint (which has no wheel here).
# What `altitude` is measured from is said where the message is used.

float64 latitude                # degrees, positive north, in (-90, 90)
float64 longitude               # degrees, positive east, in [-180, 180]
float64 altitude                # metres
