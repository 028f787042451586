# AUV depth from its pressure sensor, as received at the USV over the acoustic modem.
# header.stamp: time the depth was sampled on the AUV.
std_msgs/Header header
uint32 sequence               # modem packet counter; a gap means lost packets
float64 depth                 # [m], positive down from the sea surface
float64 depth_variance        # [m^2]
