# The paper's link budget with the noise power exactly as its text states (-97 dBm).
# It does NOT reproduce the paper's figures (see paper.yaml for why); kept for comparison.
name: paper_literal
frequency_hz: 6.0e+9
bandwidth_hz: 20.0e+6
tx_power_dbm: 17.0
tx_antenna_gain_db: 12.0
rx_antenna_gain_db: 12.0
noise_power_dbm: -97.0
