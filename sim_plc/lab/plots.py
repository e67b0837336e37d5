"""PNG plots of the lab: lag per speed with its spread, and the timeline of one paper."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sim_plc.lab.measure import section_bits  # noqa: E402
from sim_plc.lab.protocol import SEED_TABLE4, LagSeries  # noqa: E402
from sim_plc.plant.params import PlantParams  # noqa: E402
from sim_plc.plant.signals import raw_volt  # noqa: E402


def plot_lags(path: Path, series_list: list[LagSeries]) -> None:
    """Box plots of the start and stop lag per speed, each setting side by side, seed means marked."""
    speeds = series_list[0].speeds()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=True)
    width = 0.8 / len(series_list)
    colours = ("tab:red", "tab:blue", "tab:green")
    for ax, col, title, seed_idx in ((axes[0], "start_lag_m", "start of spraying", 0),
                                     (axes[1], "stop_lag_m", "stop of spraying", 1)):
        for k, ser in enumerate(series_list):
            data = []
            for s in speeds:
                v = ser.column(col, s)
                data.append(v[~np.isnan(v)])
            pos = np.arange(len(speeds)) + (k - (len(series_list) - 1) / 2) * width
            bp = ax.boxplot(data, positions=pos, widths=width * 0.9, patch_artist=True, showfliers=True,
                            flierprops={"markersize": 2})
            for patch in bp["boxes"]:
                patch.set_facecolor(colours[k % 3])
                patch.set_alpha(0.45)
            ax.plot([], [], color=colours[k % 3], lw=6, alpha=0.45,
                    label=f"compensation {'on' if ser.compensate else 'off'}")
        ax.plot(np.arange(len(speeds)), [SEED_TABLE4.get(s, (np.nan, np.nan))[seed_idx] for s in speeds],
                "k*", ms=10, label="seed 001 Table 4")
        ax.axhline(0.0, color="grey", lw=0.8)
        ax.set_xticks(np.arange(len(speeds)), [f"{s:g} km/h" for s in speeds])
        ax.set_title(f"Spatial lag at the {title}")
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("lag (m, positive = spray late)")
    axes[1].legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_timeline(path: Path, series: LagSeries, params: PlantParams, target: int = 0) -> None:
    """Sensor, valve command, valve state, pipe pressure and spray around one paper."""
    tr = series.example
    if tr is None or "optical_left" not in tr.detail:
        raise ValueError("plot_timeline: the series has no detailed example pass")
    tg = tr.course.targets[target]
    bit = section_bits(tg, params.section_heights_m, params.section_band_m)
    k = bit.bit_length() - 1
    t, x = tr.t, tr.x
    t_lead, t_trail = np.interp([tg.x_start, tg.x_end], x, t)
    sel = (t > t_lead - 1.2) & (t < t_trail + 1.5)
    ts = t[sel] - t_lead
    d = tr.detail
    fig, axes = plt.subplots(5, 1, figsize=(8, 7.5), sharex=True)
    axes[0].plot(ts, raw_volt(d["optical_left"][sel]) * params.optical_range_m / 10.0, color="tab:green")
    axes[0].set_ylabel("optical (m)")
    axes[1].step(ts, (d["valve_cmd_left"][sel] >> k) & 1, where="post", color="tab:orange")
    axes[1].set_ylabel("PLC valve\ncommand")
    axes[2].step(ts, (d["valve_open_left"][sel] >> k) & 1, where="post", color="tab:brown")
    axes[2].set_ylabel("valve open")
    axes[3].plot(ts, d["pipe_bar_left"][sel][:, k], color="tab:blue")
    axes[3].axhline(params.spray_on_pressure_bar, color="grey", ls=":", lw=1)
    axes[3].set_ylabel("nozzle\npressure (bar)")
    axes[4].step(ts, (tr.spray["left"][sel] >> k) & 1, where="post", color="tab:purple")
    axes[4].set_ylabel("spray")
    for ax in axes:
        ax.axvspan(0.0, t_trail - t_lead, color="gold", alpha=0.25)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time from the nozzle passing the paper's leading edge (s); shaded: nozzle at the paper")
    fig.suptitle(f"Paper {target + 1} at {tr.speed_mps * 3.6:g} km/h, compensation "
                 f"{'on' if series.compensate else 'off'}, section {k + 1} left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
