# Frequency of arrival (FOA) of one acoustic ping from the AUV, measured at the USV hydrophone.
# header.stamp: reception time of the ping on the USV clock. header.frame_id: hydrophone frame.
std_msgs/Header header
uint32 ping_sequence          # AUV ping counter; a gap means lost pings
float64 carrier_frequency     # nominal transmitted frequency f0 [Hz]
float64 frequency             # measured frequency of arrival [Hz]
float64 frequency_variance    # measurement noise variance [Hz^2]; 0 means unknown (use the model)
