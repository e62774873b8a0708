# The link budget of the paper's experiments (Sec. IV): 6 GHz, 20 MHz, 17 dBm transmit
# power, 12 dB antenna gain at each end, capacity B·log2(1 + SNR) with free-space gain
# 20·log10(λ / (4π d)).
#
# Noise power: the paper's text says -97 dBm, but its published figures correspond to an
# effective noise power of -67 dBm: the authors' simulator applied the value -97 as dBW
# (= -67 dBm). With -67 dBm, SNR_dB = 60.0 - 20·log10(d / 1 m) in free space, giving
# 266 Mbit/s at 10 m, 173 Mbit/s at 50 m and 133 Mbit/s at 100 m. A literal -97 dBm makes
# almost every rate feasible, and the failure regime of the paper's Figs. 4 and 5 (PRFI
# failing above about 160 Mbit/s) disappears. We reproduce the figures, so we use -67 dBm;
# `paper_literal.yaml` holds the text's -97 dBm for comparison.
name: paper
frequency_hz: 6.0e+9
bandwidth_hz: 20.0e+6
tx_power_dbm: 17.0
tx_antenna_gain_db: 12.0
rx_antenna_gain_db: 12.0
noise_power_dbm: -67.0
