"""The figures of ``cosim compare``: time histories and PSDs, FRFs, the amplitude sweep (PNG)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from cosim.analysis.frequency_response import BAND_HZ, FRF_CUTOFF_HZ, db, pattern_of  # noqa: E402
from cosim.metrics import psd  # noqa: E402


def _figure_grid(n: int):
    cols = 2
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(
        rows, cols, figsize=(12, 2.4 * rows), constrained_layout=True, squeeze=False
    )
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, axes.flat


def plot_time_and_psd(cols_mj, cols_tw, names, out_dir: Path) -> list[str]:
    t = cols_mj["time"]
    fs = 1.0 / (t[1] - t[0])
    fig, axes = _figure_grid(len(names))
    for ax, name in zip(axes, names, strict=False):
        ax.plot(t, cols_tw[name], label="twin", lw=1.2)
        ax.plot(t, cols_mj[name], "--", label="mujoco", lw=0.9)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("t (s)")
        ax.grid(True)
    axes[0].legend()
    fig.savefig(out_dir / "time_histories.png", dpi=90)
    plt.close(fig)
    fig, axes = _figure_grid(len(names))
    for ax, name in zip(axes, names, strict=False):
        for label, cols, style in (("twin", cols_tw, "-"), ("mujoco", cols_mj, "--")):
            f, p = psd(cols[name], fs)
            ax.loglog(f[1:], p[1:], style, label=label)
        ax.set_xlim(0.3, 50)
        ax.set_title(f"PSD {name}", fontsize=9)
        ax.set_xlabel("f (Hz)")
        ax.grid(True, which="both")
    axes[0].legend()
    fig.savefig(out_dir / "psd.png", dpi=90)
    plt.close(fig)
    return ["time_histories.png", "psd.png"]


def plot_frf(curves: dict, out_dir: Path) -> str:
    f = curves["freqs"]
    keep = (f > 0.2) & (f < FRF_CUTOFF_HZ)  # the multisine excites nothing above its cut-off
    names = list(curves["mujoco"])
    fig, axes = _figure_grid(len(names))
    for ax, name in zip(axes, names, strict=False):
        ax.semilogx(f[keep], db(curves["twin"][name][keep]), label="twin (analytic)")
        ax.semilogx(f[keep], db(curves["mujoco"][name][keep]), "--", label="mujoco (H1)")
        ax.axvspan(*BAND_HZ, color="0.9", zorder=0)
        ax.set_title(f"road ({pattern_of(name)}) -> {name.split('@')[0]} (dB)", fontsize=9)
        ax.set_xlabel("f (Hz)")
        ax.grid(True, which="both")
    axes[0].legend()
    fig.savefig(out_dir / "frf.png", dpi=90)
    plt.close(fig)
    return "frf.png"


def plot_amplitudes(sweep: dict, out_dir: Path) -> str:
    """Per family (ISO class, bump height) each signal's relative RMS error against the twin
    (body signals solid, travels dashed, tire loads dotted), the departure threshold black."""
    families = list(sweep["departures"])
    fig, axes = plt.subplots(
        1, len(families), figsize=(6 * len(families), 4.5), constrained_layout=True,
        squeeze=False,
    )  # fmt: skip
    for ax, family in zip(axes.flat, families, strict=True):
        cases = [c for c in sweep["cases"] if c["family"] == family]
        x = range(len(cases))
        for name in sweep["signals"]:
            kind = name.split("_")[0]
            style = {"susp": "--", "tire": ":"}.get(kind, "-")
            ax.semilogy(x, [c["rel_rms_error"].get(name, float("nan")) for c in cases],
                        "o" + style, label=name, lw=1.0, ms=3)  # fmt: skip
        ax.axhline(sweep["threshold"], color="k", ls="--", lw=0.8)
        ax.set_xticks(list(x), [c["label"] for c in cases])
        ax.set_xlabel({"iso8608": "ISO 8608 class", "bump": "bump height"}[family])
        ax.set_ylabel("rel RMS error vs twin")
        ax.grid(True, which="both")
    axes.flat[0].legend(fontsize=7, ncol=2)
    fig.savefig(out_dir / "amplitude_sweep.png", dpi=90)
    plt.close(fig)
    return "amplitude_sweep.png"
