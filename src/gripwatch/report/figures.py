"""Figures of a run in the manner of the paper's Figs. 3-9, plus an event timeline.

(a) roll, pitch, yaw rate, sideslip (paper Fig. 3); (b) vx, vy, wheel speeds and rolling radii
(Figs. 4-5); (c)-(e) Fx, Fy, Fz of each wheel (Figs. 6-8); (f) friction in use and peak friction
of each wheel (Fig. 9); (g) the detector's events over its margins (not in the paper).

Each figure shows the truth (black) where the log has ``true_`` columns, the estimate with a
+-2 sigma band where the estimate has ``<name>_std`` columns, and measured signals in grey.
The wheels always have the colours of :data:`WHEEL_COLORS` and the order fl, fr, rl, rr.
Angles are shown in degrees and forces in kN for reading; everything else in SI. Figures are
plain :class:`matplotlib.figure.Figure` objects (no pyplot state, so no GUI backend is
involved); :func:`save_figure` writes PNG and SVG atomically.

Departure from the paper: it plots the front wheels only in Figs. 4-5; here all four are
shown, and a log without truth or an estimate without std columns is drawn without them.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from gripwatch.wheels import WHEEL_NAMES

WHEEL_COLORS: Mapping[str, str] = {
    "fl": "#1f77b4",  # blue
    "fr": "#d62728",  # red
    "rl": "#2ca02c",  # green
    "rr": "#ff7f0e",  # orange
}
"""One colour per wheel, used in every figure."""

TRUTH_COLOR = "black"
MEASURED_COLOR = "0.55"
VEHICLE_COLOR = "#6a3d9a"  # estimate of a whole-vehicle quantity
KIND_COLORS: Mapping[str, str] = {  # none a wheel's or the vehicle's colour
    "friction_limit": "#8c564b",  # brown
    "wheel_lift": "#bcbd22",      # olive
    "rollover_risk": "#e377c2",   # pink
    "low_friction": "#17becf",    # cyan
}
BAND_SIGMAS = 2.0
FIGURE_NAMES: tuple[str, ...] = ("attitude", "velocities", "fx", "fy", "fz", "friction",
                                 "events")
_MAX_POINTS = 8000  # per line; longer series are reduced to a min/max envelope
_RAD2DEG = 180.0 / np.pi


# --- data access ---------------------------------------------------------------------------


def _col(frame, name: str) -> np.ndarray | None:
    if frame is None or name not in frame:
        return None
    v = np.asarray(frame[name], dtype=float)
    return v if np.any(np.isfinite(v)) else None


def _std(frame, name: str) -> np.ndarray | None:
    return _col(frame, f"{name}_std")


def _t(frame) -> np.ndarray | None:
    return _col(frame, "t")


def _reduce(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A min/max envelope of a long series, so peaks survive the reduction."""
    n = t.size
    if n <= _MAX_POINTS:
        return t, y
    buckets = _MAX_POINTS // 2
    edges = np.linspace(0, n, buckets + 1).astype(int)
    tt, yy = [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        seg = y[a:b]
        if np.all(np.isnan(seg)):
            tt += [t[a]]
            yy += [np.nan]
            continue
        i, j = a + np.nanargmin(seg), a + np.nanargmax(seg)
        for k in sorted((i, j)):
            tt.append(t[k])
            yy.append(y[k])
    return np.asarray(tt), np.asarray(yy)


def _line(ax, t, y, scale=1.0, **kw):
    if t is None or y is None:
        return None
    tt, yy = _reduce(t, y * scale)
    (h,) = ax.plot(tt, yy, **kw)
    return h


def _band(ax, t, y, std, scale=1.0, color="C0"):
    if t is None or y is None or std is None:
        return None
    step = max(1, t.size // _MAX_POINTS)
    lo = (y - BAND_SIGMAS * std) * scale
    hi = (y + BAND_SIGMAS * std) * scale
    return ax.fill_between(t[::step], lo[::step], hi[::step], color=color, alpha=0.22,
                           linewidth=0)


def _estimate(ax, est, name, scale=1.0, color=VEHICLE_COLOR, label="estimate", **kw):
    t, y = _t(est), _col(est, name)
    band = _band(ax, t, y, _std(est, name), scale, color)
    kw.setdefault("lw", 1.2)
    line = _line(ax, t, y, scale, color=color, label=label, **kw)
    return line, band


def _truth(ax, log, name, scale=1.0, **kw):
    kw.setdefault("color", TRUTH_COLOR)
    kw.setdefault("lw", 1.0)
    kw.setdefault("label", "truth")
    kw.setdefault("zorder", 3)  # drawn over the (noisier) estimate
    return _line(ax, _t(log), _col(log, name), scale, **kw)


def _fit_to_lines(axes, share: float = 3.0) -> None:
    """Keep the lines readable: a band wider than ``share`` times their range (the filter's
    start-up sigma, say) is cropped instead of squashing them into a sliver."""
    for ax in axes:
        ys = [np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()]
        ys = [y[np.isfinite(y)] for y in ys]
        ys = [y for y in ys if y.size]
        if not ys:
            continue
        lo, hi = min(float(y.min()) for y in ys), max(float(y.max()) for y in ys)
        span = max(hi - lo, 1e-9)
        cur_lo, cur_hi = ax.get_ylim()
        if cur_hi - cur_lo > share * span:
            ax.set_ylim(max(cur_lo, lo - 0.5 * span), min(cur_hi, hi + 0.5 * span))


def _finish_axes(axes, time_label="time t [s]"):
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.5)
    axes[-1].set_xlabel(time_label)


def _legend_outside(fig, handles_labels: Sequence[tuple], ncol: int | None = None):
    handles = [h for h, _ in handles_labels]
    labels = [lab for _, lab in handles_labels]
    if handles:
        fig.legend(handles, labels, loc="outside lower center",
                   ncol=ncol or min(len(handles), 6), frameon=False)


def _band_handle(color):
    return Patch(facecolor=color, alpha=0.22, label=f"estimate ±{BAND_SIGMAS:g}σ")


def _new_figure(nrows: int, ncols: int = 1, height: float = 2.0, title: str = "",
                sharey: bool = False):
    fig = Figure(figsize=(10.0, 0.9 + height * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=True, sharey=sharey, squeeze=False)
    if title:
        fig.suptitle(title, fontsize=11)
    return fig, axes


def _has_std(est, names: Iterable[str]) -> bool:
    return any(_std(est, n) is not None for n in names)


# --- (a) attitude --------------------------------------------------------------------------


def attitude_figure(log, est, title: str = "Body attitude and yaw (cf. paper Fig. 3)") -> Figure:
    """Roll, pitch, yaw rate and sideslip: truth, estimate with a 2-sigma band, measurement."""
    fig, axes = _new_figure(4, title=title)
    ax = axes[:, 0]
    sideslip_true = None
    if _col(log, "true_vx") is not None and _col(log, "true_vy") is not None:
        sideslip_true = np.arctan2(_col(log, "true_vy"), _col(log, "true_vx"))
    est_sideslip = _col(est, "sideslip")
    if est_sideslip is None and _col(est, "vx") is not None and _col(est, "vy") is not None:
        est_sideslip = np.arctan2(_col(est, "vy"), _col(est, "vx"))

    _truth(ax[0], log, "true_roll", _RAD2DEG)
    _estimate(ax[0], est, "roll", _RAD2DEG)
    ax[0].set_ylabel("roll φ [deg]")
    _truth(ax[1], log, "true_pitch", _RAD2DEG)
    _estimate(ax[1], est, "pitch", _RAD2DEG)
    ax[1].set_ylabel("pitch θ [deg]")
    _truth(ax[2], log, "true_yaw_rate", _RAD2DEG)
    _line(ax[2], _t(log), _col(log, "yaw_rate"), _RAD2DEG, color=MEASURED_COLOR, lw=0.8,
          label="measured")
    _estimate(ax[2], est, "yaw_rate", _RAD2DEG)
    ax[2].set_ylabel("yaw rate [deg/s]")
    _line(ax[3], _t(log), sideslip_true, _RAD2DEG, color=TRUTH_COLOR, lw=1.0, label="truth")
    t_est = _t(est)
    _band(ax[3], t_est, est_sideslip, _std(est, "sideslip"), _RAD2DEG, VEHICLE_COLOR)
    _line(ax[3], t_est, est_sideslip, _RAD2DEG, color=VEHICLE_COLOR, lw=1.2, label="estimate")
    ax[3].set_ylabel("sideslip β [deg]")
    _fit_to_lines(ax)
    _finish_axes(ax)

    entries = []
    if any(_col(log, c) is not None for c in ("true_roll", "true_pitch", "true_vx")):
        entries.append((Line2D([], [], color=TRUTH_COLOR), "truth"))
    if _col(log, "yaw_rate") is not None:
        entries.append((Line2D([], [], color=MEASURED_COLOR), "measured"))
    entries.append((Line2D([], [], color=VEHICLE_COLOR, lw=1.2), "estimate"))
    if _has_std(est, ("roll", "pitch", "yaw_rate", "sideslip")):
        entries.append((_band_handle(VEHICLE_COLOR), f"estimate ±{BAND_SIGMAS:g}σ"))
    _legend_outside(fig, entries)
    return fig


# --- (b) velocities, wheel speeds, radii -----------------------------------------------------


def velocity_figure(log, est,
                    title: str = "Velocities, wheel speeds, rolling radii (cf. Figs. 4-5)"
                    ) -> Figure:
    """vx, vy; wheel angular speeds and rolling radii of all wheels (truth dashed)."""
    fig, axes = _new_figure(4, title=title)
    ax = axes[:, 0]
    _line(ax[0], _t(log), _col(log, "speed"), color=MEASURED_COLOR, lw=0.8, label="measured")
    _truth(ax[0], log, "true_vx")
    _estimate(ax[0], est, "vx")
    ax[0].set_ylabel("vx [m/s]")
    _truth(ax[1], log, "true_vy")
    _estimate(ax[1], est, "vy")
    ax[1].set_ylabel("vy [m/s]")
    for w in WHEEL_NAMES:
        c = WHEEL_COLORS[w]
        _truth(ax[2], log, f"true_omega_{w}", color=c, lw=0.9, ls="--")
        _estimate(ax[2], est, f"omega_{w}", color=c, label=w)
        _truth(ax[3], log, f"true_radius_{w}", 1000.0, color=c, lw=0.9, ls="--")
        _estimate(ax[3], est, f"radius_{w}", 1000.0, color=c, label=w)
    ax[2].set_ylabel("wheel speed ω [rad/s]")
    ax[3].set_ylabel("rolling radius [mm]")
    _fit_to_lines(ax)
    _finish_axes(ax)
    entries = []
    if _col(log, "true_vx") is not None:
        entries.append((Line2D([], [], color=TRUTH_COLOR), "truth (wheels: dashed)"))
    if _col(log, "speed") is not None:
        entries.append((Line2D([], [], color=MEASURED_COLOR), "measured speed"))
    entries.append((Line2D([], [], color=VEHICLE_COLOR, lw=1.2), "estimate"))
    entries += [(Line2D([], [], color=WHEEL_COLORS[w], lw=1.2), w) for w in WHEEL_NAMES]
    if _has_std(est, ("vx", "vy", *(f"omega_{w}" for w in WHEEL_NAMES))):
        entries.append((_band_handle("0.5"), f"±{BAND_SIGMAS:g}σ"))
    _legend_outside(fig, entries, ncol=min(len(entries), 8))
    return fig


# --- (c)-(e) tire forces ---------------------------------------------------------------------

_FORCE_TITLES = {
    "fx": "Longitudinal tire forces Fx (cf. paper Fig. 6)",
    "fy": "Lateral tire forces Fy (cf. paper Fig. 7)",
    "fz": "Normal forces Fz (cf. paper Fig. 8)",
}


def wheel_force_figure(log, est, component: str, title: str | None = None) -> Figure:
    """One force component of each wheel, 2 x 2 panels (fl fr / rl rr), in kN."""
    if component not in _FORCE_TITLES:
        raise ValueError(f"component must be one of {sorted(_FORCE_TITLES)}, got {component!r}")
    fig, axes = _new_figure(2, 2, height=2.6, title=title or _FORCE_TITLES[component],
                            sharey=True)
    symbol = {"fx": "Fx", "fy": "Fy", "fz": "Fz"}[component]
    for i, w in enumerate(WHEEL_NAMES):
        ax = axes[i // 2, i % 2]
        _truth(ax, log, f"true_{component}_{w}", 1e-3)
        _estimate(ax, est, f"{component}_{w}", 1e-3, color=WHEEL_COLORS[w], label=w)
        ax.set_ylabel(f"{symbol} {w} [kN]")
        ax.set_title(w, fontsize=9, color=WHEEL_COLORS[w], loc="left")
        ax.grid(True, lw=0.4, alpha=0.5)
    for ax in axes[-1, :]:
        ax.set_xlabel("time t [s]")
    entries = []
    if _col(log, f"true_{component}_fl") is not None:
        entries.append((Line2D([], [], color=TRUTH_COLOR), "truth"))
    entries += [(Line2D([], [], color=WHEEL_COLORS[w], lw=1.2), f"estimate {w}")
                for w in WHEEL_NAMES]
    if _has_std(est, (f"{component}_{w}" for w in WHEEL_NAMES)):
        entries.append((_band_handle("0.5"), f"±{BAND_SIGMAS:g}σ"))
    _legend_outside(fig, entries)
    return fig


# --- (f) friction ----------------------------------------------------------------------------


def friction_figure(log, est, title: str = "Friction in use and peak friction (cf. Fig. 9); "
                    "estimates in each wheel's colour") -> Figure:
    """Per wheel: friction in use |F|/Fz (truth; estimate from the estimated forces; the
    paper's RLS ``mu_used``) and the peak friction mu (truth; estimate +-2 sigma)."""
    from gripwatch.detection.margins import friction_in_use

    fig, axes = _new_figure(2, 2, height=2.6, title=title, sharey=True)
    t_log, t_est = _t(log), _t(est)
    for i, w in enumerate(WHEEL_NAMES):
        ax = axes[i // 2, i % 2]
        c = WHEEL_COLORS[w]
        fx, fy, fz = (_col(log, f"true_{q}_{w}") for q in ("fx", "fy", "fz"))
        if fx is not None and fy is not None and fz is not None:
            _line(ax, t_log, friction_in_use(fx, fy, fz), color=TRUTH_COLOR, lw=0.8,
                  zorder=3)
        _truth(ax, log, f"true_mu_{w}", ls="--", lw=1.3)
        efx, efy, efz = (_col(est, f"{q}_{w}") for q in ("fx", "fy", "fz"))
        if efx is not None and efy is not None and efz is not None:
            _line(ax, t_est, friction_in_use(efx, efy, efz), color=c, lw=1.0, ls=":")
        _line(ax, t_est, _col(est, f"mu_used_{w}"), color=c, lw=0.8, alpha=0.6, ls="-.")
        _estimate(ax, est, f"mu_{w}", color=c, label=f"peak μ {w}", lw=1.6)
        ax.set_ylabel(f"friction {w} [-]")
        ax.set_title(w, fontsize=9, color=c, loc="left")
        ax.grid(True, lw=0.4, alpha=0.5)
    axes[0, 0].set_ylim(0.0, 1.4)
    for ax in axes[-1, :]:
        ax.set_xlabel("time t [s]")
    shown = WHEEL_COLORS["fl"]
    entries = []
    if _col(log, "true_mu_fl") is not None:
        entries.append((Line2D([], [], color=TRUTH_COLOR, ls="--", lw=1.3), "true peak μ"))
    if _col(log, "true_fx_fl") is not None:
        entries.append((Line2D([], [], color=TRUTH_COLOR, lw=0.8), "true |F|/Fz"))
    entries.append((Line2D([], [], color=shown, lw=1.6), "estimated peak μ"))
    if _has_std(est, (f"mu_{w}" for w in WHEEL_NAMES)):
        entries.append((_band_handle(shown), f"±{BAND_SIGMAS:g}σ"))
    entries.append((Line2D([], [], color=shown, ls=":"), "estimated |F|/Fz"))
    if _col(est, "mu_used_fl") is not None:
        entries.append((Line2D([], [], color=shown, ls="-.", alpha=0.6),
                        "RLS friction in use (paper)"))
    _legend_outside(fig, entries)
    return fig


# --- (g) events over margins -----------------------------------------------------------------


def _lane_name(kind: str, wheel: str, prefix: str = "") -> str:
    short = {"friction_limit": "friction", "wheel_lift": "lift", "rollover_risk": "rollover",
             "low_friction": "low μ"}.get(kind, kind)
    return f"{prefix}{short} {wheel}".strip()


def events_figure(est, events: Sequence, log=None, thresholds=None, true_events=None,
                  title: str = "Detected events and the margins behind them") -> Figure:
    """Timeline of the events (and the true ones, if given) over the detector's margins.

    Margins (positive safe, zero at the limit): friction ``limit - utilization``, wheel lift
    ``Fz / (fraction ref) - 1``, rollover ``1 - |LTR|`` and its predicted value, low friction
    ``mu upper bound - threshold``. Dashed: the same margins of the truth when ``log`` has it.
    """
    from gripwatch.detection.margins import estimate_margins, true_margins
    from gripwatch.detection.thresholds import load_thresholds

    th = thresholds or load_thresholds()
    m = estimate_margins(est, th)
    mt = None
    if log is not None and _col(log, "true_fz_fl") is not None:
        try:
            mt = true_margins(log, th)
        except ValueError:
            mt = None
    fig = Figure(figsize=(10.0, 10.5), layout="constrained")
    axes = fig.subplots(5, 1, sharex=True, height_ratios=[1.4, 1, 1, 1, 1])
    fig.suptitle(title, fontsize=11)

    # lanes: every (kind, wheel) that has an event, true ones first
    lanes: list[tuple[str, list]] = []
    for prefix, evs in (("true ", true_events or []), ("", events or [])):
        keys = sorted({(e.kind, e.wheel) for e in evs},
                      key=lambda k: (list(KIND_COLORS).index(k[0]) if k[0] in KIND_COLORS
                                     else 9, k[1]))
        for kind, wheel in keys:
            lanes.append((_lane_name(kind, wheel, prefix),
                          [e for e in evs if e.kind == kind and e.wheel == wheel]))
    ax = axes[0]
    for y, (_name, evs) in enumerate(lanes):
        for e in evs:
            color = KIND_COLORS.get(e.kind, "0.3")
            is_true = _name.startswith("true ")
            ax.broken_barh([(e.t_start, max(e.t_end - e.t_start, 1e-3))], (y - 0.35, 0.7),
                           facecolors=color, alpha=0.35 if is_true else 0.8,
                           edgecolor=color)
            t_limit = getattr(e, "t_limit", None)
            if t_limit is not None:
                ax.plot([t_limit, t_limit], [y - 0.4, y + 0.4], color="black", lw=1.5)
    ax.set_yticks(range(len(lanes)), [name for name, _ in lanes], fontsize=8)
    ax.set_ylim(-0.8, max(len(lanes), 1) - 0.2)
    ax.invert_yaxis()
    ax.set_ylabel("events (kind, wheel)")
    if not lanes:
        ax.text(0.5, 0.5, "no events", transform=ax.transAxes, ha="center", va="center")

    t = m.t
    for i, w in enumerate(WHEEL_NAMES):
        c = WHEEL_COLORS[w]
        _line(axes[1], t, m.friction_limit[:, i], color=c, lw=1.0)
        _line(axes[2], t, m.wheel_lift[:, i], color=c, lw=1.0)
        _line(axes[4], t, m.low_friction[:, i], color=c, lw=1.0)
        if mt is not None:
            _line(axes[1], mt.t, mt.friction_limit[:, i], color=c, lw=0.8, ls="--")
            _line(axes[2], mt.t, mt.wheel_lift[:, i], color=c, lw=0.8, ls="--")
            _line(axes[4], mt.t, mt.low_friction[:, i], color=c, lw=0.8, ls="--")
    _line(axes[3], t, m.rollover, color=VEHICLE_COLOR, lw=1.0)
    _line(axes[3], t, 1.0 - np.abs(m.ltr_predicted), color=VEHICLE_COLOR, lw=0.8, alpha=0.5)
    if mt is not None:
        _line(axes[3], mt.t, mt.rollover, color=TRUTH_COLOR, lw=0.8, ls="--")
    axes[1].axhline(th.friction.limit - th.friction.warning, color="0.3", lw=0.8, ls=":")
    axes[3].axhline(1.0 - th.rollover.warning, color="0.3", lw=0.8, ls=":")
    axes[1].set_ylabel("friction margin\nlimit − utilization [-]")
    axes[2].set_ylabel("wheel-lift margin\nFz/(k·ref) − 1 [-]")
    axes[3].set_ylabel("rollover margin\n1 − |LTR| [-]")
    axes[4].set_ylabel("low-μ margin\nμ upper − thr. [-]")
    for a in axes[1:]:
        a.axhline(0.0, color="black", lw=0.9)
        a.grid(True, lw=0.4, alpha=0.5)
    # the lower limits follow the data (down to a floor, so that one wild sample of a lifted
    # wheel does not squash the rest): a margin off the panel hides how far past it went
    def low(floor, *series):
        finite = [float(np.nanmin(s, initial=np.inf)) for s in series if s is not None]
        return max(floor, min([*finite, 0.0]) - 0.05)

    axes[1].set_ylim(min(-0.4, low(-1.5, m.friction_limit)), 1.05)
    axes[2].set_ylim(-1.1, max(3.0, min(12.0, float(np.nanmax(m.wheel_lift, initial=3.0)))))
    axes[3].set_ylim(min(-0.1, low(-1.2, m.rollover, 1.0 - np.abs(m.ltr_predicted))), 1.05)
    axes[4].set_ylim(-0.5, 1.2)
    axes[-1].set_xlabel("time t [s]")
    axes[0].grid(True, axis="x", lw=0.4, alpha=0.5)

    entries = [(Line2D([], [], color=WHEEL_COLORS[w]), w) for w in WHEEL_NAMES]
    entries.append((Line2D([], [], color=VEHICLE_COLOR), "vehicle"))
    entries.append((Line2D([], [], color=VEHICLE_COLOR, alpha=0.5), "predicted"))
    if mt is not None:
        entries.append((Line2D([], [], color="0.3", ls="--"), "truth"))
    entries.append((Line2D([], [], color="0.3", ls=":"), "warning level"))
    entries.append((Line2D([], [], color="black", lw=1.5), "limit crossed"))
    entries += [(Patch(facecolor=c, alpha=0.8), k) for k, c in KIND_COLORS.items()]
    _legend_outside(fig, entries, ncol=6)
    return fig


# --- all figures, saving -----------------------------------------------------------------------


def make_figure(name: str, log, est, events: Sequence = (), thresholds=None,
                true_events: Sequence | None = None) -> Figure:
    """One of the figures (a)-(g) by name (:data:`FIGURE_NAMES`). ``log`` may be None."""
    if name == "attitude":
        return attitude_figure(log, est)
    if name == "velocities":
        return velocity_figure(log, est)
    if name in ("fx", "fy", "fz"):
        return wheel_force_figure(log, est, name)
    if name == "friction":
        return friction_figure(log, est)
    if name == "events":
        return events_figure(est, events, log, thresholds, true_events)
    raise ValueError(f"no figure {name!r}; the figures are {', '.join(FIGURE_NAMES)}")


def make_figures(log, est, events: Sequence = (), thresholds=None,
                 true_events: Sequence | None = None) -> dict[str, Figure]:
    """All figures (a)-(g) by name (:data:`FIGURE_NAMES`). ``log`` may be None."""
    return {name: make_figure(name, log, est, events, thresholds, true_events)
            for name in FIGURE_NAMES}


def save_figure(fig: Figure, stem: str | Path, formats: Sequence[str] = ("png", "svg"),
                dpi: int = 110) -> list[Path]:
    """Write ``fig`` as ``stem.png``, ``stem.svg`` (or other formats), each atomically."""
    from gripwatch.io import atomic_output

    stem = Path(stem)
    out = []
    engine = fig.get_layout_engine()
    try:
        for fmt in formats:
            path = stem.with_name(f"{stem.name}.{fmt}")
            with atomic_output(path) as tmp:
                fig.savefig(tmp, format=fmt, dpi=dpi)
            out.append(path)
            # the constrained layout is a third of a save: lay out once, keep it for the rest
            fig.set_layout_engine("none")
    finally:
        fig.set_layout_engine(engine)
    return out


def save_figures(figures: Mapping[str, Figure], out_dir: str | Path,
                 formats: Sequence[str] = ("png", "svg")) -> dict[str, list[Path]]:
    """Save every figure of :func:`make_figures` into ``out_dir`` (created if needed)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return {name: save_figure(fig, out_dir / name, formats) for name, fig in figures.items()}


def figure_png_bytes(fig: Figure, dpi: int = 100) -> bytes:
    """The figure as PNG bytes (for embedding in the HTML report)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()
