"""The validation tables of docs/validation.md and the README, measured:
``python validation/run.py [--quick] [--seeds 1 2 3]``.

1. Estimator accuracy on the project's own simulated logs with model mismatch (truth car:
   mass +5 %, inertias +10 %, a Magic Formula tire the estimator never sees; estimator:
   the nominal Table 1 car), with sensor noise and bias, on mu 0.3, 0.5, 0.8 and 1.0 across
   the maneuvers, for the standard and the paper's sensor sets; against the targets of
   issue 3.
2. The same metrics on the independent reference logs (``shared/data/reference-logs``).
3. Detection against the truth: episodes detected, missed, false alarms, warning lead
   times; the benign ten-minute drive.
4. Grades: braking, a lane change and a ramp steer on 4 % up and down against the flat road.
5. Filter consistency on the simulator's logs: NEES and NIS over 50 Monte Carlo runs
   (``validation/consistency.py``); the coverage of every reported 2-sigma band
   (``validation/coverage.py``); the input checks on logs whose sensors are right; the
   normal forces when the estimator is given the truth car's mass (how much of their miss
   is the mass).
6. An independent car on more maneuvers: logs of the CommonRoad multi-body model
   (``validation/independent_model.py``, needs ``pip install commonroad-vehicle-models``;
   its logs are cached in ``validation/.cache``), estimated with the reference logs' vehicle
   file.

Prints markdown. Nothing here is tuned: it runs the library as a user would.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from gripwatch.detection.detector import detect, score_events, true_events
from gripwatch.detection.margins import static_wheel_loads
from gripwatch.estimation import estimate
from gripwatch.estimation.metrics import estimation_metrics
from gripwatch.model.params import load_vehicle
from gripwatch.simulation import perturbed_vehicle, simulate
from gripwatch.wheels import WHEEL_NAMES

sys.path.insert(0, str(Path(__file__).resolve().parent))  # independent_model.py beside this

MANEUVERS = ("ramp-steer", "step-steer", "sine-dwell", "lane-change", "brake", "brake-turn")
MUS = (0.3, 0.5, 0.8, 1.0)
REFERENCE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "reference-logs"

# (label, how to read it from the metrics, target, unit shown)
TARGETS = (
    ("vx RMSE", lambda q: q["vx"]["rmse"], 0.1, "m/s"),
    ("sideslip RMSE", lambda q: math.degrees(q["sideslip"]["rmse"]), 0.5, "deg"),
    ("roll RMSE", lambda q: math.degrees(q["roll"]["rmse"]), 0.3, "deg"),
    ("pitch RMSE", lambda q: math.degrees(q["pitch"]["rmse"]), 0.3, "deg"),
    ("Fx per wheel RMSE (worst wheel)",
     lambda q: max(q[f"fx_{w}"]["rmse_pct"] for w in WHEEL_NAMES), 5.0, "% wheel load"),
    ("Fy per axle RMSE (worst axle)",
     lambda q: max(q[f"fy_{a}"]["rmse_pct"] for a in ("front", "rear")), 5.0,
     "% axle load"),
    ("Fz per wheel RMSE (worst wheel)",
     lambda q: max(q[f"fz_{w}"]["rmse_pct"] for w in WHEEL_NAMES), 5.0, "% wheel load"),
    ("friction in use RMSE (worst wheel)",
     lambda q: max(q[f"mu_used_{w}"]["rmse"] for w in WHEEL_NAMES), 0.05, "-"),
)


def _peak_summary(metrics_list):
    """Window-weighted time in band and 2-sigma coverage over every wheel of every run."""
    total = in_band = covered = 0.0
    for m in metrics_list:
        for entry in m["peak_mu"].values():
            w = entry.get("window_s") or 0.0
            if w > 0 and entry["time_in_band"] is not None:
                total += w
                in_band += w * entry["time_in_band"]
                covered += w * (entry["coverage_2sigma"] or 0.0)
    if total == 0:
        return math.nan, math.nan, 0.0
    return in_band / total, covered / total, total


def accuracy(sensors: str, maneuvers, mus, seeds=(1,)) -> str:
    nominal = load_vehicle()
    truth = perturbed_vehicle(nominal)
    rows = {label: [] for label, *_ in TARGETS}
    metrics_list = []
    runs = []
    for maneuver in maneuvers:
        for mu in mus:
            for seed in seeds:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    log = simulate(maneuver, mu=mu, vehicle=truth, seed=seed)
                est = estimate(log, nominal, sensors=sensors).frame
                m = estimation_metrics(log, est, nominal)
                metrics_list.append(m)
                m["rolled_over_at"] = log.attrs.get("rolled_over_at")
                m["wheel_lift"] = bool((log[[f"true_fz_{w}" for w in WHEEL_NAMES]]
                                        .to_numpy() <= 0).any())
                runs.append((maneuver, mu, seed, m))
                for label, get, _target, _unit in TARGETS:
                    rows[label].append((get(m["quantities"]), maneuver, mu))
    lines = [f"| quantity ({sensors} sensors) | target | median | worst (run) | runs meeting |",
             "| --- | --- | --- | --- | --- |"]
    for label, _get, target, unit in TARGETS:
        values = np.array([v for v, *_ in rows[label]])
        worst = int(np.nanargmax(values))
        _, wm, wmu = rows[label][worst]
        ok = int(np.sum(values <= target))
        lines.append(f"| {label} | <= {target:g} {unit} | {np.nanmedian(values):.3g} |"
                     f" {values[worst]:.3g} ({wm}, mu {wmu}) | {ok}/{len(values)} |")
    band, cover, window = _peak_summary(metrics_list)
    lines.append(f"| peak mu within 0.1, share of the evaluation windows | >= 0.9 |"
                 f" {band:.2f} (all runs) | | {window:.0f} s of windows |")
    lines.append(f"| peak mu 2-sigma band covers truth, same windows | >= 0.9 |"
                 f" {cover:.2f} (all runs) | | |")
    return "\n".join(lines), runs


def normal_forces_given_mass(maneuvers=MANEUVERS, mus=MUS, seed: int = 1) -> str:
    """Fz per wheel when the estimator is given the truth car's masses (its inertias, tires
    and drag still the nominal ones): how much of the Fz miss is the mass alone."""
    nominal = load_vehicle()
    truth = perturbed_vehicle(nominal)
    told_mass = perturbed_vehicle(nominal, inertia_factor=1.0)
    worst = []
    for maneuver in maneuvers:
        for mu in mus:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                log = simulate(maneuver, mu=mu, vehicle=truth, seed=seed)
            est = estimate(log, told_mass).frame
            q = estimation_metrics(log, est, nominal)["quantities"]  # the tables' scale
            worst.append(max(q[f"fz_{w}"]["rmse_pct"] for w in WHEEL_NAMES))
    worst = np.array(worst)
    misses = [f"{m} mu {mu} {v:.1f}" for (m, mu), v in
              zip([(m, mu) for m in maneuvers for mu in mus], worst, strict=True)
              if v > 5.0]
    return (f"Fz per wheel RMSE (worst wheel) <= 5 % of the static wheel load in "
            f"{int(np.sum(worst <= 5.0))}/{len(worst)} runs, median {np.median(worst):.2f} %;"
            f" misses: {', '.join(misses) or 'none'}")


def per_run_table(runs) -> str:
    lines = ["| maneuver | mu | vx | beta deg | roll deg | Fx % | Fy axle % | Fz % | mu used |"
             " peak mu in band | 2-sigma cover | truth |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for maneuver, mu, _seed, m in runs:
        vals = [get(m["quantities"]) for _l, get, _t, _u in TARGETS]
        band, cover, window = _peak_summary([m])
        band_text = "-" if window == 0 else f"{band:.2f}"
        cover_text = "-" if window == 0 else f"{cover:.2f}"
        notes = []
        if m.get("rolled_over_at") is not None:
            notes.append(f"rolls over at {m['rolled_over_at']:.1f} s")
        elif m.get("wheel_lift"):
            notes.append("a wheel lifts")
        lines.append(f"| {maneuver} | {mu} | {vals[0]:.3f} | {vals[1]:.2f} | {vals[2]:.2f} |"
                     f" {vals[4]:.1f} | {vals[5]:.1f} | {vals[6]:.1f} | {vals[7]:.3f} |"
                     f" {band_text} | {cover_text} | {', '.join(notes)} |")
    return "\n".join(lines)


def reference_logs() -> str:
    if not REFERENCE.is_dir():
        return "(reference logs not found)"
    lines = ["| log | vx m/s | sideslip deg | roll deg | pitch deg | Fx % (worst) |"
             " Fy axle % (worst) | Fz % (worst) | mu used (worst) | final peak mu (true) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for folder in sorted(p for p in REFERENCE.iterdir() if p.is_dir()):
        vehicle = load_vehicle(folder / "vehicle.toml")
        from gripwatch.io import read_log

        log = read_log(folder / "log.csv").frame
        est = estimate(log, vehicle).frame
        m = estimation_metrics(log, est, vehicle)
        q = m["quantities"]
        vals = [get(q) for _l, get, _t, _u in TARGETS]
        last = est.iloc[-1]
        finals = ", ".join(f"{w} {last[f'mu_{w}']:.2f}+-{2 * last[f'mu_{w}_std']:.2f}"
                           for w in WHEEL_NAMES)
        true_mu = log[f"true_mu_{WHEEL_NAMES[0]}"].iloc[-1]
        lines.append(f"| {folder.name} | {vals[0]:.3f} | {vals[1]:.2f} | {vals[2]:.2f} |"
                     f" {vals[3]:.2f} | {vals[4]:.1f} | {vals[5]:.1f} | {vals[6]:.1f} |"
                     f" {vals[7]:.3f} | {finals} ({true_mu}) |")
    return "\n".join(lines)


def detection(maneuvers=(("ramp-steer", 0.3), ("ramp-steer", 0.5), ("ramp-steer", 0.8),
                         ("step-steer", 0.3), ("lane-change", 0.3), ("lane-change", 0.5),
                         ("lane-change", 0.8), ("lane-change", 1.0), ("j-turn", 1.0),
                         ("sine-dwell", 0.8), ("brake", 0.3), ("brake", 0.8),
                         ("brake-turn", 0.3), ("benign", 0.8), ("start-stop", 0.8))) -> str:
    nominal = load_vehicle()
    truth_car = perturbed_vehicle(nominal)
    loads = static_wheel_loads(nominal)
    lines = ["| maneuver | mu | kind | true | detected | missed | false alarms |"
             " min lead s |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for maneuver, mu in maneuvers:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            log = simulate(maneuver, mu=mu, vehicle=truth_car, seed=7)
        est = estimate(log, nominal).frame
        scores = score_events(detect(est, static_loads=loads),
                              true_events(log, static_loads=loads))
        for kind, s in scores["by_kind"].items():
            if s["true"] == 0 and s["reported"] == 0:
                continue
            lead = "-" if s["min_lead_time"] is None else f"{s['min_lead_time']:.2f}"
            lines.append(f"| {maneuver} | {mu} | {kind} | {s['true']} | {s['detected']} |"
                         f" {s['missed']} | {s['false_alarms']} | {lead} |")
        if scores["total"]["reported"] == 0 and scores["total"]["true"] == 0:
            lines.append(f"| {maneuver} | {mu} | (none) | 0 | 0 | 0 | 0 | - |")
    return "\n".join(lines)


def grades(runs=(("brake", 0.8), ("lane-change", 0.8), ("ramp-steer", 0.5)),
           grade_values=(0.0, 0.04, -0.04)) -> str:
    """The same runs on a flat road and on 4 % up and down (seed 1, standard sensors)."""
    from gripwatch.model.params import GRAVITY
    from gripwatch.scenarios.road import Road

    nominal = load_vehicle()
    truth_car = perturbed_vehicle(nominal)
    weight_along = truth_car.mass.total * GRAVITY * 0.04 / math.sqrt(1.0 + 0.04**2)
    lines = [f"(f_0 against the truth car's m g sin(theta) of +-{weight_along:.0f} N)", "",
             "| run | grade | sideslip deg | Fz % (worst) | mu used (worst) |"
             " mass / nominal (truth 1.05) | f_0 N |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for maneuver, mu in runs:
        cells = {key: [] for key in ("beta", "fz", "mu", "mass", "f0")}
        for grade in grade_values:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                log = simulate(maneuver, mu=mu, vehicle=truth_car, seed=1,
                               road=Road.uniform(mu).with_grade(grade))
            result = estimate(log, nominal)
            q = estimation_metrics(log, result.frame, nominal)["quantities"]
            cells["beta"].append(f"{math.degrees(q['sideslip']['rmse']):.2f}")
            cells["fz"].append(f"{max(q[f'fz_{w}']['rmse_pct'] for w in WHEEL_NAMES):.1f}")
            cells["mu"].append(f"{max(q[f'mu_used_{w}']['rmse'] for w in WHEEL_NAMES):.3f}")
            cells["mass"].append(f"{result.info['mass_final'] / nominal.mass.total:.3f}")
            cells["f0"].append(f"{result.info['road_force_final']:.0f}")
        grades_text = " / ".join("0" if g == 0 else f"{100 * g:+.0f} %" for g in grade_values)
        lines.append(f"| {maneuver}, mu {mu} | {grades_text} | "
                     + " | ".join(" / ".join(cells[k]) for k in ("beta", "fz", "mu", "mass",
                                                                  "f0")) + " |")
    return "\n".join(lines)


INDEPENDENT_RUNS = (("lane-change", 0.8), ("lane-change", 0.5), ("lane-change", 0.3),
                    ("sine-dwell", 1.0), ("sine-dwell", 0.5), ("step-steer", 1.0),
                    ("step-steer", 0.5), ("ramp-steer", 1.0), ("ramp-steer", 0.8),
                    ("ramp-steer", 0.5), ("brake-turn", 0.8), ("brake-turn", 0.5),
                    ("brake", 0.3), ("accelerate", 0.3), ("j-turn", 0.8))
CACHE = Path(__file__).resolve().parent / ".cache"


def independent_model(runs=INDEPENDENT_RUNS, seed: int = 1) -> str:
    import independent_model as im

    if not im.available():
        return "(commonroad-vehicle-models not installed)"
    if not (REFERENCE / "ramp-steer-mu0.3" / "vehicle.toml").is_file():
        return "(reference logs' vehicle file not found)"
    import pandas as pd

    vehicle = load_vehicle(REFERENCE / "ramp-steer-mu0.3" / "vehicle.toml")
    CACHE.mkdir(exist_ok=True)
    # the cached logs are the generator's: a changed generator writes new ones
    version = hashlib.sha1(Path(im.__file__).read_bytes()).hexdigest()[:8]
    lines = ["| maneuver | mu | most of mu used (truth) | vx | beta deg | roll deg | Fx % |"
             " Fy axle % | Fz % | mu used | peak mu in band | 2-sigma cover |"
             " final peak mu fl fr rl rr |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for maneuver, mu in runs:
        path = CACHE / f"{maneuver}-mu{mu}-seed{seed}-{version}.parquet"
        if path.is_file():
            log = pd.read_parquet(path)
        else:
            log = im.simulate_log(im.maneuvers(mu)[maneuver], mu, seed=seed)
            log.to_parquet(path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            est = estimate(log, vehicle).frame
        m = estimation_metrics(log, est, vehicle)
        vals = [get(m["quantities"]) for _l, get, _t, _u in TARGETS]
        band, cover, window = _peak_summary([m])
        used = max((np.hypot(log[f"true_fx_{w}"], log[f"true_fy_{w}"])
                    / log[f"true_fz_{w}"]).max() for w in WHEEL_NAMES) / mu
        last = est.iloc[-1]
        finals = " ".join(f"{last[f'mu_{w}']:.2f}" for w in WHEEL_NAMES)
        band_text = "-" if window == 0 else f"{band:.2f}"
        cover_text = "-" if window == 0 else f"{cover:.2f}"
        lines.append(f"| {maneuver} | {mu} | {used:.2f} | {vals[0]:.3f} | {vals[1]:.2f} |"
                     f" {vals[2]:.2f} | {vals[4]:.1f} | {vals[5]:.1f} | {vals[6]:.1f} |"
                     f" {vals[7]:.3f} | {band_text} | {cover_text} | {finals} |")
    return "\n".join(lines)


def plausibility(seeds=(1, 2, 3)) -> str:
    """The input checks (``gripwatch.estimation.plausibility``) on logs whose sensors are
    right: every warning here would be a false one."""
    from gripwatch.estimation.plausibility import implausible_sensors, stuck_sensors

    def notes(log, vehicle):
        tire = vehicle.tire
        return (implausible_sensors(log, tire.effective_rolling_radius or tire.unloaded_radius,
                                    vehicle.geometry.wheelbase) + stuck_sensors(log))

    nominal = load_vehicle()
    truth = perturbed_vehicle(nominal)
    checked, found = 0, []
    for seed in seeds:
        for maneuver in (*MANEUVERS, "split-brake", "j-turn", "benign"):
            for mu in MUS:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    log = simulate(maneuver, mu=mu, vehicle=truth, seed=seed)
                checked += 1
                found += [f"{maneuver} mu {mu} seed {seed}: {n}" for n in notes(log, nominal)]
    reference = load_vehicle(REFERENCE / "ramp-steer-mu0.3" / "vehicle.toml")
    for path in sorted(CACHE.glob("*.parquet")):
        import pandas as pd

        checked += 1
        found += [f"{path.stem}: {n}" for n in notes(pd.read_parquet(path), reference)]
    for name in ("brake-mu0.8", "ramp-steer-mu0.3"):
        folder = REFERENCE / name
        if (folder / "log.csv").is_file():
            import pandas as pd

            checked += 1
            found += [f"{name}: {n}" for n in notes(pd.read_csv(folder / "log.csv"),
                                                    load_vehicle(folder / "vehicle.toml"))]
    return "\n".join([f"{checked} logs checked (the project's maneuvers on mu"
                      f" {', '.join(map(str, MUS))}, seeds {', '.join(map(str, seeds))}; the"
                      " independent model's cached logs; the reference logs):"
                      f" {len(found)} warnings", *found])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two maneuvers, two mu values")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1],
                        help="simulation seeds of the accuracy tables (noise, biases): each"
                             " run once per seed (default: 1, the tables')")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    maneuvers = MANEUVERS[:2] if args.quick else MANEUVERS
    mus = (0.3, 0.8) if args.quick else MUS
    for sensors in ("standard", "paper"):
        table, runs = accuracy(sensors, maneuvers, mus, seeds=tuple(args.seeds))
        seeds = "" if args.seeds == [1] else f" (seeds {', '.join(map(str, args.seeds))})"
        print(f"\n### Accuracy, {sensors} sensor set{seeds}\n\n{table}\n")
        if sensors == "standard" and len(args.seeds) == 1:
            print(f"Per run (standard sensors):\n\n{per_run_table(runs)}\n")
    if not args.quick:
        from consistency import consistency
        from coverage import coverage

        print("\n### Filter consistency on the simulator\n")
        print(f"{consistency()}\n\n{consistency(sensors='paper')}\n")
        print(f"\n### Coverage of the reported 2-sigma bands\n\n{coverage()}\n")
        print(f"\n### Input checks on logs whose sensors are right\n\n{plausibility()}\n")
        print("\n### Normal forces given the truth car's mass (standard sensors)\n\n"
              f"{normal_forces_given_mass()}\n")
    print(f"\n### Reference logs (independent multibody model)\n\n{reference_logs()}\n")
    print(f"\n### Detection against the truth\n\n{detection()}\n")
    print(f"\n### Grades\n\n{grades()}\n")
    print(f"\n### Independent model, more maneuvers\n\n{independent_model()}\n")
    print(f"(validation ran in {time.perf_counter() - started:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
