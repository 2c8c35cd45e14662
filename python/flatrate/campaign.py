"""flatrate.campaign — Monte Carlo flight campaigns over flatrate.sim, serial or on Dask
(issue 13 part 4).

    python -m flatrate.campaign run -n 200 --out out/campaign.csv            # serial
    python -m flatrate.campaign run -n 3000 --workers 2 --out out/c.csv     # Dask LocalCluster
    python -m flatrate.campaign run -n 3000 --scheduler tcp://host:8786     # an existing cluster
    python -m flatrate.campaign report out/campaign.csv --figure out/campaign.png
    python -m flatrate.campaign replay --seed 1 --index 17                   # one flight again

Every flight is drawn from (campaign seed, flight index) alone, so a flight is the same
whether it runs serially, on any Dask worker, or alone with `replay`; the rows are sorted by
index, so serial and Dask runs give identical files. Each flight draws:

* a vehicle (examples/models: FireFly, tilted hexacopter, quadrotor X and +) and a controller
  (inversion, SE(3), cascade);
* 3-5 random waypoints in a box (x, y in [-2, 2] m, z in [1, 3] m); the planned reference must
  stay above the floor (default 0.5 m, certified from bounds on the plan's extrema before flight:
  a plan below it is redrawn, at most 20 times, and counted in `redraws`);
* steady wind 0-15 m/s along +x with Dryden gusts (w20 = the speed);
* pose latency 0-50 ms, and a pose dropout (2 s) in a quarter of the flights;
* on the hexacopters, rotor 1 stopping 2 s into the flight in a third of their flights
  (the quadrotors cannot survive a rotor failure without giving up yaw, not drawn);
* model error up to the given fraction when the plant supports it (flatrate.sim.fly's
  model_error; until then none, and the column says 0).

A row per flight: the draw, the metrics flatrate-fly prints, `crashed`, `crash_reason`, and a
`replay` command. `report` gives the crash rate with its 95 % Clopper-Pearson interval and the
error distribution (median, 95th percentile, max) per vehicle, controller and wind band.
"""
from __future__ import annotations

import argparse
import csv
import inspect
import math
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import FlatrateError, _REPO

VEHICLES = ("firefly", "hexacopter_tilted", "quadrotor_x", "quadrotor_plus")
HEXACOPTERS = ("firefly", "hexacopter_tilted")
CONTROLLERS = ("inversion", "se3", "cascade")
WIND_BANDS = ((0.0, 5.0), (5.0, 10.0), (10.0, 15.0 + 1e-9), (15.0 + 1e-9, 20.0), (20.0, 25.0 + 1e-9),
              (25.0 + 1e-9, 30.0 + 1e-9))


@dataclass
class CampaignSpec:
    """What a campaign draws from. Defaults: the envelope of issue 13 part 4."""
    seed: int = 1
    wind_min: float = 0.0            # [m/s]
    wind_max: float = 15.0           # [m/s]
    latency_max: float = 0.05        # [s]
    dropout_fraction: float = 0.25
    failure_fraction: float = 1 / 3  # of the hexacopter flights
    model_error: float = 0.0         # fraction, when the plant supports it
    floor: float = 0.5               # [m]
    box_lo: tuple = (-2.0, -2.0, 1.0)
    box_hi: tuple = (2.0, 2.0, 3.0)
    duration: float = 2.0            # hover measured after the trajectory [s]
    settle_time: float = -1.0        # [s]; < 0: the runner's default
    noise: bool = True
    vehicles: tuple = VEHICLES
    controllers: tuple = CONTROLLERS


@dataclass
class Flight:
    """One drawn flight (all it needs to fly again)."""
    index: int
    seed: int                 # the plant's seed
    vehicle: str
    controller: str
    scenario: str             # diagonal (plain), dropout, rotor-failure: their events
    waypoints: list = field(default_factory=list)
    wind: float = 0.0
    latency: float = 0.0
    model_error: float = 0.0


def _rng(spec: CampaignSpec, index: int, attempt: int = 0) -> np.random.Generator:
    # One independent stream per (campaign seed, flight, attempt): no shared state.
    return np.random.default_rng([int(spec.seed), int(index), int(attempt), 0x66726174])


def draw(spec: CampaignSpec, index: int, attempt: int = 0) -> Flight:
    """The flight `index` of the campaign (deterministic); `attempt` redraws its waypoints."""
    r = _rng(spec, index)
    vehicle = spec.vehicles[int(r.integers(len(spec.vehicles)))]
    controller = spec.controllers[int(r.integers(len(spec.controllers)))]
    wind = float(r.uniform(spec.wind_min, spec.wind_max))
    latency = float(r.uniform(0.0, spec.latency_max))
    u = float(r.uniform())
    if vehicle in HEXACOPTERS and u < spec.failure_fraction:
        scenario = "rotor-failure"
    elif float(r.uniform()) < spec.dropout_fraction:
        scenario = "dropout"
    else:
        scenario = "diagonal"
    rw = _rng(spec, index, attempt + 1)
    n = int(rw.integers(3, 6))
    lo, hi = np.asarray(spec.box_lo), np.asarray(spec.box_hi)
    w = lo + (hi - lo) * rw.uniform(size=(n, 3))
    # consecutive waypoints at least 0.5 m apart (the planner refuses identical ones)
    for i in range(1, n):
        while np.linalg.norm(w[i] - w[i - 1]) < 0.5:
            w[i] = lo + (hi - lo) * rw.uniform(size=3)
    return Flight(index=index, seed=int(spec.seed) * 1_000_003 + index, vehicle=vehicle, controller=controller,
                  scenario=scenario, waypoints=np.round(w, 6).tolist(), wind=round(wind, 6),
                  latency=round(latency, 6), model_error=spec.model_error)


def _urdf(vehicle: str) -> str:
    return str(_REPO / "examples" / "models" / f"{vehicle}.urdf")


def _fly(flight: Flight, spec: CampaignSpec, log=None) -> dict:
    from . import sim
    with tempfile.TemporaryDirectory(prefix="flatrate-campaign-") as tmp:
        wp = Path(tmp) / "waypoints.csv"
        wp.write_text("".join(f"{x:.6f}, {y:.6f}, {z:.6f}\n" for x, y, z in flight.waypoints))
        kwargs = dict(urdf=_urdf(flight.vehicle), controller=flight.controller, seed=flight.seed,
                      noise=spec.noise, wind_speed=flight.wind, duration=spec.duration,
                      settle_time=spec.settle_time,
                      pose_latency=flight.latency, waypoints=wp, floor=spec.floor, log=log)
        if flight.model_error and "model_error" in inspect.signature(sim.fly).parameters:
            kwargs["model_error"] = f"random:{flight.model_error}"
        return sim.fly(flight.scenario, **kwargs)


def replay_command(spec: CampaignSpec, index: int) -> str:
    """The command that flies flight `index` again: it names every option that differs from
    the default, since they all change what is drawn or how it is flown."""
    d = CampaignSpec()
    extra = ""
    for opt, attr in (("--wind-min", "wind_min"), ("--wind-max", "wind_max"), ("--model-error", "model_error"),
                      ("--floor", "floor"), ("--duration", "duration")):
        if getattr(spec, attr) != getattr(d, attr):
            extra += f" {opt} {getattr(spec, attr):g}"
    for opt, attr in (("--vehicles", "vehicles"), ("--controllers", "controllers")):
        if tuple(getattr(spec, attr)) != tuple(getattr(d, attr)):
            extra += f" {opt} {','.join(getattr(spec, attr))}"
    return f"python -m flatrate.campaign replay --seed {spec.seed}{extra} --index {index}"


ROW_KEYS = ("index", "seed", "vehicle", "controller", "scenario", "wind", "latency", "model_error",
            "num_waypoints", "redraws", "status", "crashed", "crash_reason", "rms_position_error",
            "max_position_error", "rms_attitude_error", "max_rotor_saturation", "max_tilt", "altitude_loss",
            "replay")


def run_one(spec: CampaignSpec, index: int) -> dict:
    """Draw and fly flight `index`; a row. A plan below the floor is redrawn (counted); any
    other refusal is a row with status 'error' and its message (never silently dropped)."""
    redraws = 0
    while True:
        f = draw(spec, index, redraws)
        try:
            m = _fly(f, spec)
            status, reason = "ok", m.get("crash_reason", "")
            break
        except FlatrateError as e:
            if "position box" in str(e) and redraws < 20:
                redraws += 1
                continue
            m, status, reason = {}, "error", str(e)
            break
    row = {"index": index, "seed": f.seed, "vehicle": f.vehicle, "controller": f.controller,
           "scenario": f.scenario, "wind": f.wind, "latency": f.latency, "model_error": f.model_error,
           "num_waypoints": len(f.waypoints), "redraws": redraws, "status": status,
           "crashed": int(bool(m.get("crashed", False))), "crash_reason": reason or "",
           "replay": replay_command(spec, index)}
    for k in ("rms_position_error", "max_position_error", "rms_attitude_error", "max_rotor_saturation",
              "max_tilt", "altitude_loss"):
        row[k] = m.get(k, float("nan"))
    return row


def _run_batch(spec_dict: dict, indices: list) -> list:
    spec = CampaignSpec(**spec_dict)
    return [run_one(spec, i) for i in indices]


def run(spec: CampaignSpec, n: int, *, first: int = 0, workers: int = 0, scheduler: str | None = None,
        batch: int = 8) -> list:
    """Fly flights first .. first + n - 1. workers = 0 and no scheduler: in this process;
    otherwise on Dask (a LocalCluster of `workers` one-thread processes, or the cluster at
    `scheduler`), in batches of `batch` flights. Rows sorted by index."""
    indices = list(range(first, first + n))
    if not workers and not scheduler:
        rows = [run_one(spec, i) for i in indices]
    else:
        from dask.distributed import Client, LocalCluster
        cluster = None
        if scheduler:
            client = Client(scheduler)
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        try:
            sd = asdict(spec)
            futures = [client.submit(_run_batch, sd, indices[i:i + batch], pure=False)
                       for i in range(0, len(indices), batch)]
            rows = [r for fut in futures for r in fut.result()]
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    rows.sort(key=lambda r: r["index"])
    return rows


def write_rows(rows: list, path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=ROW_KEYS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
        fh.flush()
        os.fsync(fh.fileno())


def read_rows(path) -> list:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k in ("index", "seed", "num_waypoints", "redraws", "crashed"):
            r[k] = int(r[k])
        for k in ("wind", "latency", "model_error", "rms_position_error", "max_position_error",
                  "rms_attitude_error", "max_rotor_saturation", "max_tilt", "altitude_loss"):
            r[k] = float(r[k])
    return rows


# --- statistics ---------------------------------------------------------------------------------
def _binom_cdf(x: int, n: int, p: float) -> float:
    """P(X <= x), X ~ Binomial(n, p), summed in log space (exact up to round-off)."""
    if p <= 0.0:
        return 1.0
    if p >= 1.0:
        return 1.0 if x >= n else 0.0
    lp, lq = math.log(p), math.log1p(-p)
    terms = [math.lgamma(n + 1) - math.lgamma(k + 1) - math.lgamma(n - k + 1) + k * lp + (n - k) * lq
             for k in range(0, x + 1)]
    m = max(terms)
    return min(1.0, math.exp(m) * sum(math.exp(t - m) for t in terms))


def _bisect(f, lo: float, hi: float) -> float:
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if f(mid):
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def clopper_pearson(x: int, n: int, confidence: float = 0.95) -> tuple:
    """Exact (Clopper-Pearson) two-sided interval for a binomial proportion x / n."""
    if n <= 0 or x < 0 or x > n:
        raise ValueError(f"need 0 <= x <= n, n > 0; got x={x}, n={n}")
    a = 1.0 - confidence
    lower = 0.0 if x == 0 else _bisect(lambda p: 1.0 - _binom_cdf(x - 1, n, p) >= a / 2, 0.0, 1.0)
    upper = 1.0 if x == n else _bisect(lambda p: _binom_cdf(x, n, p) <= a / 2, 0.0, 1.0)
    return lower, upper


def wind_band(w: float) -> str:
    for lo, hi in WIND_BANDS:
        if lo <= w < hi:
            return f"{lo:.0f}-{hi:.0f}"
    return f">{WIND_BANDS[-1][1]:.0f}"


def summarize(rows: list) -> dict:
    """Crash rate (with its 95 % interval) over the flights flown, and the RMS error
    distribution of the flights that did not crash, per vehicle, controller and wind band."""
    flown = [r for r in rows if r["status"] == "ok"]
    errors = [r for r in rows if r["status"] != "ok"]
    crashes = sum(r["crashed"] for r in flown)
    out = {"flights": len(rows), "flown": len(flown), "errors": len(errors), "crashes": crashes,
           "redraws": sum(r["redraws"] for r in rows)}
    if flown:
        lo, hi = clopper_pearson(crashes, len(flown))
        out["crash_rate"] = crashes / len(flown)
        out["crash_rate_95"] = [lo, hi]
    groups = {}
    for r in flown:
        groups.setdefault((r["vehicle"], r["controller"], wind_band(r["wind"])), []).append(r)
    table = []
    for key in sorted(groups):
        g = groups[key]
        e = np.array([r["rms_position_error"] for r in g if not r["crashed"]])
        row = {"vehicle": key[0], "controller": key[1], "wind": key[2], "n": len(g),
               "crashes": sum(r["crashed"] for r in g)}
        if e.size:
            row.update(median=float(np.median(e)), p95=float(np.percentile(e, 95)), max=float(e.max()))
        table.append(row)
    out["groups"] = table
    return out


def report_text(s: dict) -> str:
    lines = [f"flights {s['flights']}, flown {s['flown']}, errors {s['errors']}, crashes {s['crashes']}, "
             f"plans redrawn for the floor {s['redraws']}"]
    if "crash_rate" in s:
        lo, hi = s["crash_rate_95"]
        lines.append(f"crash rate {100 * s['crash_rate']:.3f} % (95 % Clopper-Pearson {100 * lo:.3f} - "
                     f"{100 * hi:.3f} %)")
    lines.append("| vehicle | controller | wind [m/s] | n | crashes | RMS median [cm] | 95th [cm] | max [cm] |")
    lines.append("|---|---|---|---|---|---|---|---|")
    for g in s["groups"]:
        def cm(k):
            return f"{100 * g[k]:.2f}" if k in g else "-"
        lines.append(f"| {g['vehicle']} | {g['controller']} | {g['wind']} | {g['n']} | {g['crashes']} | "
                     f"{cm('median')} | {cm('p95')} | {cm('max')} |")
    return "\n".join(lines)


def figure(rows: list, path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    flown = [r for r in rows if r["status"] == "ok"]
    fig, axes = plt.subplots(1, len(CONTROLLERS), figsize=(4 * len(CONTROLLERS), 3.6), sharey=True)
    for ax, c in zip(np.atleast_1d(axes), CONTROLLERS):
        for v in VEHICLES:
            g = [r for r in flown if r["controller"] == c and r["vehicle"] == v]
            ok = [r for r in g if not r["crashed"]]
            ax.scatter([r["wind"] for r in ok], [100 * r["rms_position_error"] for r in ok], s=8, label=v)
            bad = [r for r in g if r["crashed"]]
            if bad:
                ax.scatter([r["wind"] for r in bad], [100 * max(r["rms_position_error"], 1e-3) for r in bad],
                           marker="x", color="k", s=20)
        ax.set_title(c)
        ax.set_xlabel("wind [m/s]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("RMS position error [cm] (x: crashed)")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


# --- command line -------------------------------------------------------------------------------
def _spec_from(args) -> CampaignSpec:
    def names(text, allowed, what):
        got = tuple(x for x in text.split(",") if x)
        bad = [x for x in got if x not in allowed]
        if not got or bad:
            raise SystemExit(f"flatrate-campaign: unknown {what} {', '.join(bad) or repr(text)} "
                             f"(choose from {', '.join(allowed)})")
        return got
    if not (0.0 <= args.wind_min <= args.wind_max):
        raise SystemExit(f"flatrate-campaign: need 0 <= --wind-min <= --wind-max, got {args.wind_min}, {args.wind_max}")
    return CampaignSpec(seed=args.seed, wind_min=args.wind_min, wind_max=args.wind_max, model_error=args.model_error,
                        floor=args.floor, duration=args.duration,
                        vehicles=names(args.vehicles, VEHICLES, "vehicle"),
                        controllers=names(args.controllers, CONTROLLERS, "controller"))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="flatrate-campaign", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    for name in ("run", "replay"):
        q = sub.add_parser(name)
        q.add_argument("--seed", type=int, default=1)
        q.add_argument("--wind-min", type=float, default=0.0)
        q.add_argument("--wind-max", type=float, default=15.0)
        q.add_argument("--vehicles", default=",".join(VEHICLES), help="comma-separated")
        q.add_argument("--controllers", default=",".join(CONTROLLERS), help="comma-separated")
        q.add_argument("--model-error", type=float, default=0.0)
        q.add_argument("--floor", type=float, default=0.5)
        q.add_argument("--duration", type=float, default=2.0)
    r = sub.choices["run"]
    r.add_argument("-n", type=int, default=100)
    r.add_argument("--first", type=int, default=0)
    r.add_argument("--workers", type=int, default=0, help="Dask LocalCluster workers (0: serial)")
    r.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    r.add_argument("--out", default="out/campaign.csv")
    sub.choices["replay"].add_argument("--index", type=int, required=True)
    sub.choices["replay"].add_argument("--log", default=None, help="write the flight's CSV log here")
    rep = sub.add_parser("report")
    rep.add_argument("csv")
    rep.add_argument("--figure", default=None)
    args = p.parse_args(argv)
    if args.cmd == "run":
        if args.n <= 0:
            p.error("-n must be positive")
        spec = _spec_from(args)
        t0 = time.monotonic()
        rows = run(spec, args.n, first=args.first, workers=args.workers, scheduler=args.scheduler)
        dt = time.monotonic() - t0
        write_rows(rows, args.out)
        print(report_text(summarize(rows)))
        print(f"{len(rows)} flights in {dt:.1f} s: {len(rows) / dt:.3f} flights/s -> {args.out}")
        return 0
    if args.cmd == "replay":
        spec = _spec_from(args)
        row = run_one(spec, args.index)
        f = draw(spec, args.index, row["redraws"])
        print({**asdict(f), **row})
        if args.log:
            _fly(f, spec, log=args.log)
        return 0
    rows = read_rows(args.csv)
    print(report_text(summarize(rows)))
    if args.figure:
        figure(rows, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
