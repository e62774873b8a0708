"""Fit the vehicle response model to SITL timed flights and say how well it predicts them.

    python benchmarks/sitl_flight.py --autopilot both --timed --json OUT.json
    python benchmarks/fit_response.py OUT.ardupilot.npz OUT.px4.npz [--save-test-data DIR]

Each ``.npz`` holds per relay the velocities the timed mode commanded (``cmd<k>``: t, east,
north, up) and the recorded ``GLOBAL_POSITION_INT`` (``t<k>``, ``xyz<k>``, ``v<k>``).
Printed per autopilot: the fitted :class:`~prfi_ros.mission.response.VehicleResponse`
(both relays pooled), the RMS velocity error of the fit, and the open-loop prediction of
each relay's positions (the recorded commands flown through the model from the recorded
start) against the recording: the largest and RMS distance. The figures go into
``prfi_ros/mission/sitl_calibration.py`` with the command and date.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from prfi_ros.mission.response import VehicleResponse, fit_response, simulate_velocity


def _relays(data: np.lib.npyio.NpzFile) -> list[int]:
    return sorted(int(k[3:]) for k in data.files if k.startswith("cmd"))


def _prediction(
    model: VehicleResponse,
    cmd: np.ndarray,
    t: np.ndarray,
    xyz: np.ndarray,
    v: np.ndarray,
    ff: float,
) -> tuple[float, float, float]:
    """(velocity RMS m/s, largest and RMS position error m) of the open-loop prediction."""
    keep = (t >= cmd[0, 0]) & (t <= cmd[-1, 0])
    t, xyz, v = t[keep], xyz[keep], v[keep]
    flown = simulate_velocity(model, cmd[:, 0], cmd[:, 1:], t, v0=v[0], ff=ff)
    steps = np.diff(t)[:, None]
    pos = xyz[0] + np.vstack([np.zeros(3), np.cumsum(0.5 * (flown[1:] + flown[:-1]) * steps, 0)])
    gap = np.linalg.norm(pos - xyz, axis=1)
    return (
        float(np.sqrt(np.mean((flown - v) ** 2))),
        float(gap.max()),
        float(np.sqrt(np.mean(gap**2))),
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("recordings", type=Path, nargs="+")
    parser.add_argument("--save-test-data", type=Path, default=None)
    parser.add_argument(
        "--ff",
        type=float,
        default=0.0,
        help="the acceleration feed-forward (1/s) the flights were flown with",
    )
    args = parser.parse_args(argv)
    out = {}
    for path in args.recordings:
        autopilot = path.suffixes[-2].lstrip(".") if len(path.suffixes) > 1 else path.stem
        data = np.load(path)
        relays = _relays(data)
        flights = [
            (data[f"cmd{k}"][:, 0], data[f"cmd{k}"][:, 1:], data[f"t{k}"], data[f"v{k}"])
            for k in relays
        ]
        model, rms = fit_response(flights, args.ff)
        params = ", ".join(f"{k} {v:.3f}" for k, v in model.to_dict().items())
        print(f"{autopilot}: fitted to both relays: {params}; velocity RMS {rms:.3f} m/s")
        lead = model.lead_s(args.ff)
        print(f"  lead: horizontal {lead:.2f} s, vertical {model.lead_z_s:.2f} s")
        rows = []
        for k in relays:
            pred = _prediction(
                model, data[f"cmd{k}"], data[f"t{k}"], data[f"xyz{k}"], data[f"v{k}"], args.ff
            )
            print(
                f"  UAV {k}: velocity RMS {pred[0]:.3f} m/s, position max {pred[1]:.2f} m, "
                f"RMS {pred[2]:.2f} m (open loop from the recorded start)"
            )
            rows.append(pred)
        out[autopilot] = {"response": model.to_dict(), "prediction": rows}
        if args.save_test_data is not None:
            args.save_test_data.mkdir(parents=True, exist_ok=True)
            k = relays[-1]
            np.savez_compressed(
                args.save_test_data / f"sitl_timed_{autopilot}_uav{k}.npz",
                cmd=data[f"cmd{k}"].astype(np.float32),
                t=data[f"t{k}"].astype(np.float32),
                xyz=data[f"xyz{k}"].astype(np.float32),
                v=data[f"v{k}"].astype(np.float32),
            )
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
