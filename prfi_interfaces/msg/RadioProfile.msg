# Link budget used to turn path loss into capacity: c = B * log2(1 + SNR).
string name                  # profile name, e.g. "paper"
float64 frequency_hz         # carrier frequency, Hz
float64 bandwidth_hz         # bandwidth B, Hz
float64 tx_power_dbm         # transmit power of the BS and every UAV, dBm
float64 tx_antenna_gain_db   # transmit antenna gain, dB
float64 rx_antenna_gain_db   # receive antenna gain, dB
float64 noise_power_dbm      # noise power at the receiver, dBm
