"""What a calibration writes: the vehicle profile (TOML, provenance in comments), fit statistics
(JSON) and plots (matplotlib, imported only when plots are asked for)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge.calibrate.fit import FitResult
from hil_bridge.calibrate.replay import Replay
from sim_core.vehicles import VehicleProfile, profile_to_dict

__all__ = ["profile_toml", "replay_csv", "replay_plots", "replay_stats", "write_report"]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    return repr(float(v)) if isinstance(v, float) else repr(v)


_FROM_RECORD = {
    "environment.rho_kg_m3": "the fit window's mean in-situ density (CTD, TEOS-10)",
    "geometry.reference_temperature_c": "the fit window's median CTD temperature",
}


def profile_toml(
    profile: VehicleProfile, fits: Sequence[FitResult], header: Sequence[str], base_name: str
) -> str:
    """The profile as TOML: every key, each fitted value with its 1-sigma, where it came from."""
    fitted = {p.name: (p, f) for f in fits for p in f.params}
    lines = [f"# {h}" if h else "#" for h in header]
    for sec, table in profile_to_dict(profile).items():
        lines.append("")
        lines.append(f"[{sec}]")
        for key, value in table.items():
            full = f"{sec}.{key}"
            text = f"{key} = {_toml_value(value)}"
            if full in fitted:
                p, f = fitted[full]
                note = f"fitted ({f.mode}): +- {p.sigma:.3g} (1 sigma)"
                if p.at_bound:
                    note += f", BOUNDED to the physical range {p.lower:.6g}..{p.upper:.6g}"
                text = f"{text:44s} # {note}"
            elif full in _FROM_RECORD and fits:
                text = f"{text:44s} # {_FROM_RECORD[full]}"
            elif full == "geometry.hull_volume_m3" or sec == "vehicle":
                pass
            elif sec == "kinematic":
                text = f"{text:44s} # from {base_name}"
            lines.append(text)
    return "\n".join(lines) + "\n"


def replay_stats(rp: Replay) -> dict[str, Any]:
    m = rp.mask
    dw = rp.model_w_m_s[m] - rp.w_m_s[m]
    dp = np.degrees(rp.model_pitch_rad[m] - rp.pitch_rad[m])
    dz = rp.model_depth_m[m] - rp.depth_m[m]
    return {
        "mode": rp.mode,
        "window_s": [float(rp.t_s[0]), float(rp.t_s[-1])],
        "samples_compared": int(m.sum()),
        "resets": len(rp.resets_s),
        "w_rms_cm_s": round(rp.w_rms_m_s * 100.0, 3),
        "w_bias_cm_s": round(float(dw.mean()) * 100.0, 3) if dw.size else math.nan,
        "pitch_rms_deg": round(rp.pitch_rms_deg, 3),
        "pitch_bias_deg": round(float(dp.mean()), 3) if dp.size else math.nan,
        "depth_rms_m": round(float(np.sqrt(np.mean(dz**2))), 3) if dz.size else math.nan,
    }


def replay_csv(rp: Replay, path: Path) -> None:
    """One row per record time: model against measured depth, w (positive up) and pitch (deg, nose up)."""
    cols = np.column_stack(
        [
            rp.t_s,
            rp.model_depth_m,
            rp.depth_m,
            rp.model_w_m_s,
            rp.w_m_s,
            np.degrees(rp.model_pitch_rad),
            np.degrees(rp.pitch_rad),
            rp.mask.astype(float),
        ]
    )
    header = "m_present_time,model_depth_m,depth_m,model_w_m_s,w_m_s,model_pitch_deg,pitch_deg,compared"
    with path.open("w", encoding="utf-8") as fh:
        fh.write(header + "\n")
        for row in cols:
            fh.write(
                f"{row[0]:.3f},{row[1]:.3f},{row[2]:.3f},{row[3]:.5f},{row[4]:.5f},{row[5]:.3f},{row[6]:.3f},{int(row[7])}\n"
            )


def replay_plots(rp: Replay, folder: Path, tag: str) -> list[Path]:
    """Depth, w and pitch against time, model and measured (compared samples marked)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    t = (rp.t_s - rp.t_s[0]) / 60.0
    fig, ax = plt.subplots(3, 1, figsize=(11, 8), sharex=True)
    ax[0].plot(t, rp.depth_m, "k-", lw=1, label="measured (CTD)")
    ax[0].plot(t, rp.model_depth_m, "r-", lw=1, label=f"model ({rp.mode})")
    ax[0].invert_yaxis()
    ax[0].set_ylabel("depth (m)")
    ax[1].plot(t, rp.w_m_s * 100, "k.", ms=2, label="measured")
    ax[1].plot(t, rp.model_w_m_s * 100, "r-", lw=1, label="model")
    ax[1].plot(t[rp.mask], rp.w_m_s[rp.mask] * 100, "o", mfc="none", mec="b", ms=3, label="compared")
    ax[1].set_ylabel("w (cm/s, up)")
    ax[2].plot(t, np.degrees(rp.pitch_rad), "k.", ms=2, label="measured")
    ax[2].plot(t, np.degrees(rp.model_pitch_rad), "r-", lw=1, label="model")
    ax[2].set_ylabel("pitch (deg, nose up)")
    ax[2].set_xlabel("minutes from the window start")
    for r in rp.resets_s:
        for a in ax:
            a.axvline((r - rp.t_s[0]) / 60.0, color="0.8", lw=0.5)
    ax[0].legend(loc="lower right", fontsize=8)
    ax[1].legend(loc="lower right", fontsize=8)
    ax[0].set_title(f"{tag}: w RMS {rp.w_rms_m_s * 100:.2f} cm/s, pitch RMS {rp.pitch_rms_deg:.2f} deg")
    fig.tight_layout()
    out = folder / f"{tag}.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return [out]


def write_report(folder: Path, summary: dict[str, Any], replays: dict[str, Replay], plots: bool = True) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "fit.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    for tag, rp in replays.items():
        replay_csv(rp, folder / f"{tag}.csv")
        if plots:
            replay_plots(rp, folder, tag)
