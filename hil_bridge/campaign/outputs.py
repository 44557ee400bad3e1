"""A campaign's files: the results table (Parquet, CSV beside it), the spec and the seeds, the plots.

``DIR/results.parquet`` and ``DIR/results.csv``: one row per run, sorted by index (columns in
:mod:`hil_bridge.campaign.runone`); ``DIR/tracks.parquet``: run, t_s, north_m, east_m (one point a
minute); ``DIR/spec.toml`` (the spec as given) and ``DIR/seeds.csv`` (index, seed and every draw);
``DIR/campaign.json`` (the execution summary and the statistics); plots ``mission_time_energy.png``,
``tracks.png`` (every track over the rig's DEM, waypoints and their radius) and
``waypoint_probability.png``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge.campaign.spec import CampaignSpec

__all__ = ["statistics", "write_outputs"]

DETERMINISTIC_EXCLUDE = ("wall_s", "cpu_s", "worker")
"""Row columns that depend on where and when a run ran, not on the spec and index."""


def _rows(results: dict[int, dict[str, Any]]) -> list[dict[str, Any]]:
    return [results[i]["row"] for i in sorted(results)]


def statistics(results: dict[int, dict[str, Any]]) -> dict[str, Any]:
    rows = [r for r in _rows(results) if r.get("error") is None and "mission_time_s" in r]

    def pct(key: str) -> dict[str, float] | None:
        v = np.array([float(r[key]) for r in rows if r.get(key) is not None and math.isfinite(float(r[key]))])
        if v.size == 0:
            return None
        return {"mean": round(float(v.mean()), 3), "p5": round(float(np.percentile(v, 5)), 3),
                "p50": round(float(np.percentile(v, 50)), 3), "p95": round(float(np.percentile(v, 95)), 3)}

    n_wp = max((int(r.get("waypoints_total", 0)) for r in rows), default=0)
    p_wp = [round(sum(1 for r in rows if math.isfinite(float(r.get(f"wp{i}_t_s", math.nan)))) / len(rows), 4)
            if rows else None for i in range(n_wp)]
    return {"runs_ok": len(rows), "runs_with_error": len(results) - len(rows),
            "missions_done": sum(1 for r in rows if r.get("done")), "p_reach_waypoint": p_wp,
            **{k: pct(k) for k in ("mission_time_s", "energy_total_wh", "energy_pump_wh", "dist_water_m",
                                     "dist_ground_m", "dr_error_max_m", "area_mapped_dvl_m2", "surfacings")}}


def write_outputs(out: Path, spec: CampaignSpec, results: dict[int, dict[str, Any]], summary: dict[str, Any],
                  *, plots: bool = True) -> list[Path]:
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    rows = _rows(results)
    cols: list[str] = []
    for r in rows:
        cols.extend(k for k in r if k not in cols)
    table = pa.table({c: [r.get(c) for r in rows] for c in cols}) if rows else pa.table({})
    pq.write_table(table, out / "results.parquet")
    pacsv.write_csv(table, out / "results.csv")
    tr = [(i, *p) for i in sorted(results) for p in results[i]["track"]]
    pq.write_table(pa.table({"run": [t[0] for t in tr], "t_s": [t[1] for t in tr], "north_m": [t[2] for t in tr],
                             "east_m": [t[3] for t in tr]}), out / "tracks.parquet")
    (out / "spec.toml").write_text(spec.text or json.dumps(spec.as_dict(), indent=1, default=str))
    seed_cols = ("index", "seed", "start_offset_s", "start_dn_m", "start_de_m", "vehicle_draws", "mission_draws")
    pacsv.write_csv(pa.table({c: [r.get(c) for r in rows] for c in seed_cols}), out / "seeds.csv")
    written += [out / n for n in ("results.parquet", "results.csv", "tracks.parquet", "spec.toml", "seeds.csv")]
    doc = {"spec": spec.as_dict() | {"text": None}, "execution": summary, "statistics": statistics(results)}
    (out / "campaign.json").write_text(json.dumps(doc, indent=1, default=str) + "\n")
    written.append(out / "campaign.json")
    if plots and rows:
        written += _plots(out, spec, results)
    return written


def _plots(out: Path, spec: CampaignSpec, results: dict[int, dict[str, Any]]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in _rows(results) if r.get("error") is None and "mission_time_s" in r]
    written = []
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    axes[0].hist([r["mission_time_s"] / 3600.0 for r in rows], bins=20, color="steelblue")
    axes[0].set_xlabel("mission time (h)")
    axes[0].set_ylabel("runs")
    axes[1].hist([r["energy_total_wh"] for r in rows], bins=20, color="darkorange")
    axes[1].set_xlabel("energy used (Wh: pump + battery motor + thruster + hotel)")
    fig.suptitle(f"{spec.name}: {len(rows)} runs")
    fig.tight_layout()
    p = out / "mission_time_energy.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    written.append(p)

    from hil_bridge.campaign.runone import rig_variant  # noqa: F401  (the rig's frame and seabed below)
    from hil_bridge.environment.dem import open_profile_seabed
    from hil_bridge.rig import load_rig
    from sim_core.environment.profile import load_environment

    rig = load_rig(spec.rig)
    if rig.environment is None:  # a rig placed by its flight computer: no DEM to draw the tracks over
        return written
    env = load_environment(rig.environment)
    frame = env.frame()
    seabed = open_profile_seabed(env, frame)
    fig, ax = plt.subplots(figsize=(7, 7))
    allp = np.array([(n, e) for i in results for (_, n, e) in results[i]["track"]]) if rows else np.zeros((0, 2))
    if allp.size:
        pad = 300.0
        n0, n1, e0, e1 = allp[:, 0].min() - pad, allp[:, 0].max() + pad, allp[:, 1].min() - pad, allp[:, 1].max() + pad
        if seabed is not None:
            gn, ge = np.linspace(n0, n1, 60), np.linspace(e0, e1, 60)
            z = np.array([[seabed.depth(float(a), float(b)) for b in ge] for a in gn])
            if np.isfinite(z).any():
                cs = ax.contourf(ge, gn, z, levels=12, cmap="Blues")
                fig.colorbar(cs, ax=ax, shrink=0.8, label="seabed depth (m)")
        for i in sorted(results):
            t = np.asarray(results[i]["track"])
            if t.size:
                ax.plot(t[:, 2], t[:, 1], lw=0.6, alpha=0.5, color="k")
    if rig.mission is not None:
        w = np.array([frame.ned_of(la, lo, 0.0)[:2] for la, lo in rig.mission.waypoints], dtype=float)
        ax.plot(w[:, 1], w[:, 0], "r^", ms=8, label="waypoints")
        for wn, we in w:
            ax.add_patch(plt.Circle((we, wn), rig.mission.waypoint_radius_m, fill=False, color="r", lw=0.8))
        ax.legend(loc="best")
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"{spec.name}: true tracks of {len(results)} runs")
    fig.tight_layout()
    p = out / "tracks.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    written.append(p)

    st = statistics(results)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    pw = st["p_reach_waypoint"]
    ax.bar(range(len(pw)), pw, color="seagreen")
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("waypoint")
    ax.set_ylabel("P(reached)")
    ax.set_xticks(range(len(pw)))
    ax.set_title(f"probability of reaching each waypoint ({st['runs_ok']} runs)")
    fig.tight_layout()
    p = out / "waypoint_probability.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    written.append(p)
    return written
