"""Link budget: from distance (m) and absorption (dB) to Shannon capacity (bit/s).

``SNR_dB = P_tx + G_tx + G_rx + 20·log10(λ / (4π d)) − A − N`` and
``c = B · log2(1 + SNR)``, with ``λ = c₀ / f`` and ``A`` the absorption along the link.

>>> radio = RadioProfile(6e9, 20e6, 17.0, 12.0, 12.0, -67.0)
>>> [round(float(c) / 1e6) for c in radio.capacity_bps([10.0, 50.0, 100.0])]
[266, 173, 133]
>>> round(float(radio.max_distance_m(100e6)), 1)
179.4
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from prfi_ros.planning.config_paths import (
    key_name,
    kind_of,
    read_config_yaml,
    shown,
    yaml_number,
)
from prfi_ros.planning.errors import ConfigError

SPEED_OF_LIGHT_MPS = 299_792_458.0


@dataclass(frozen=True)
class RadioProfile:
    """A link budget: carrier (Hz), bandwidth (Hz), powers (dBm) and antenna gains (dB)."""

    frequency_hz: float
    bandwidth_hz: float
    tx_power_dbm: float
    tx_antenna_gain_db: float
    rx_antenna_gain_db: float
    noise_power_dbm: float
    name: str = "custom"

    def __post_init__(self) -> None:
        for key in ("frequency_hz", "bandwidth_hz"):
            v = getattr(self, key)
            if isinstance(v, bool) or not np.isfinite(v) or v <= 0:
                raise ConfigError(key, f"must be a finite positive number, got {v!r}")
        for key in ("tx_power_dbm", "tx_antenna_gain_db", "rx_antenna_gain_db", "noise_power_dbm"):
            v = getattr(self, key)
            if isinstance(v, bool) or not np.isfinite(v):
                raise ConfigError(key, f"must be a finite number, got {v!r}")

    @property
    def wavelength_m(self) -> float:
        """Carrier wavelength (m)."""
        return SPEED_OF_LIGHT_MPS / self.frequency_hz

    @property
    def snr_at_1m_db(self) -> float:
        """SNR (dB) in free space at 1 m; the SNR at d metres is this minus 20·log10(d)."""
        return (
            self.tx_power_dbm
            + self.tx_antenna_gain_db
            + self.rx_antenna_gain_db
            + 20.0 * np.log10(self.wavelength_m / (4.0 * np.pi))
            - self.noise_power_dbm
        )

    def snr_db(self, distance_m: np.ndarray, absorption_db: np.ndarray | float = 0.0) -> np.ndarray:
        """SNR (dB) at ``distance_m`` with ``absorption_db`` of extra loss (+inf at 0 m)."""
        d = np.asarray(distance_m, dtype=float)
        with np.errstate(divide="ignore"):
            return self.snr_at_1m_db - 20.0 * np.log10(d) - np.asarray(absorption_db, dtype=float)

    def capacity_bps(
        self, distance_m: np.ndarray, absorption_db: np.ndarray | float = 0.0
    ) -> np.ndarray:
        """Capacity ``B·log2(1 + SNR)`` in bit/s (inf at 0 m)."""
        snr = self.snr_db(distance_m, absorption_db)
        with np.errstate(over="ignore"):
            # log2(1 + 10^(x/10)) computed stably for large and small SNRs
            return self.bandwidth_hz * np.logaddexp2(0.0, snr * (np.log2(10.0) / 10.0))

    def max_distance_m(self, rate_bps: np.ndarray | float) -> np.ndarray:
        """c⁻¹(r): the largest free-space distance (m) with capacity >= ``rate_bps``.

        Infinite for a rate <= 0.
        """
        r = np.asarray(rate_bps, dtype=float)
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            snr_lin = np.expm1(np.log(2.0) * r / self.bandwidth_hz)
            snr_db = 10.0 * np.log10(snr_lin)
            d = 10.0 ** ((self.snr_at_1m_db - snr_db) / 20.0)
        return np.where(r <= 0, np.inf, d)

    def to_dict(self) -> dict[str, Any]:
        """The profile as a plain mapping (the YAML keys)."""
        return asdict(self)


_RADIO_KEYS = (
    "frequency_hz",
    "bandwidth_hz",
    "tx_power_dbm",
    "tx_antenna_gain_db",
    "rx_antenna_gain_db",
    "noise_power_dbm",
)


def radio_from_mapping(data: Mapping[str, Any], name: str = "custom") -> RadioProfile:
    """Build a profile from a mapping of the YAML keys; ConfigError names a bad key."""
    if not isinstance(data, Mapping):
        raise ConfigError("radio", f"expected a mapping, got {shown(data)}")
    unknown = set(data) - set(_RADIO_KEYS) - {"name", "description"}
    if unknown:
        raise ConfigError(
            key_name(sorted(unknown, key=str)[0]), f"unknown key (allowed: {list(_RADIO_KEYS)})"
        )
    values = {}
    for key in _RADIO_KEYS:
        if key not in data:
            raise ConfigError(key, "required key is missing")
        values[key] = yaml_number(data[key], key)
    return RadioProfile(**values, name=str(data.get("name", name)))


def load_radio_profile(name_or_path: str | Path) -> RadioProfile:
    """Load a radio profile from a YAML file, or a bundled one by name (e.g. ``"paper"``)."""
    data, file = read_config_yaml(name_or_path, "radio")
    if not isinstance(data, Mapping):  # e.g. any text file: name it, never quote it
        raise ConfigError(
            str(name_or_path),
            f"{file} is not a radio profile: it holds {kind_of(data)}, not radio keys",
        )
    return radio_from_mapping(data, name=file.stem)
