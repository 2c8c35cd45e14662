"""flatrate.campaign — Monte Carlo flight campaigns over flatrate.sim, serial or on Dask
(issue 13 part 4).

    flatrate-campaign run -n 200 --out out/campaign.csv            # serial, in this process
    flatrate-campaign run -n 3000 --workers 2 --out out/c.csv     # Dask LocalCluster (the campaign extra)
    flatrate-campaign run -n 3000 --scheduler tcp://host:8786     # an existing cluster
    flatrate-campaign report out/campaign.csv --figure out/campaign.png
    flatrate-campaign replay --seed 1 --index 17                   # one flight again

(`python -m flatrate.campaign` is the same program.) Every option is checked before a flight
flies: a bad one exits 2 with one line. A run shows its progress (a bar on a terminal, a count
line otherwise), and exits 1 when any flight ended in an error (the summary says how many).

Every flight is drawn from (campaign seed, flight index) alone, so a flight is the same
whether it runs serially, on any Dask worker, or alone with `replay`; the rows are sorted by
index, so serial and Dask runs give identical files. Each flight draws:

* a vehicle (examples/models: FireFly, tilted hexacopter, quadrotor X and +) and a controller
  (inversion, SE(3), cascade);
* 3-5 random waypoints in a box (x, y in [-2, 2] m, z in [1, 3] m); the planned reference must
  stay 0.3 m (the floor margin) above the floor (default 0.5 m, certified from bounds on the plan's extrema before flight:
  a plan below it is redrawn, at most 20 times, and counted in `redraws`);
* steady wind 0-25 m/s along +x with Dryden gusts (w20 = the speed);
* pose latency 0-50 ms;
* one event: on the hexacopters, in a third of their flights, a random rotor stopping at a
  random time of the measured part (flatrate.sim.fly's fault_rotor / fault_time; the flight
  then goes on at least 5 s after the loss); otherwise a pose dropout (2 s) in a quarter of
  the flights; otherwise none (the quadrotors cannot survive a rotor failure without giving
  up yaw: outside the envelope, not drawn);
* model error up to the given fraction when the plant supports it (flatrate.sim.fly's
  model_error; until then none, and the column says 0).

A row per flight: the draw, the metrics flatrate-fly prints, `crashed`, `crash_reason`, its
`outcome` (ok, crash, descent: ended in the autopilot's controlled descent, refused: the runner
refused it before take-off, error: it failed in flight) and a `replay` command. `report` gives
the crash rate with its 95 % Clopper-Pearson interval and the error distribution (median, 95th
percentile, max) per controller, vehicle and wind band, and per event class (rotor loss,
dropout, none); descents and refusals are counted apart, never as successes; a flight that
crashed before its measured part has no error (NaN), and counts as a crash.
"""
from __future__ import annotations

import argparse
import csv
import inspect
import io
import math
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import INTERNAL_ERROR, FlatrateError, model

VEHICLES = ("firefly", "hexacopter_tilted", "quadrotor_x", "quadrotor_plus")
HEXACOPTERS = ("firefly", "hexacopter_tilted")
NUM_ROTORS = {"firefly": 6, "hexacopter_tilted": 6, "quadrotor_x": 4, "quadrotor_plus": 4}  # examples/models
EVENTS = ("rotor-loss", "dropout", "none")
OUTCOMES = ("ok", "crash", "descent", "refused", "error")
VMAX, AMAX = 2.0, 2.5   # the diagonal scenario's planner limits [m/s], [m/s^2], which the flights keep
CONTROLLERS = ("inversion", "se3", "cascade", "indi")
WIND_BANDS = ((0.0, 5.0), (5.0, 10.0), (10.0, 15.0 + 1e-9), (15.0 + 1e-9, 20.0), (20.0, 25.0 + 1e-9),
              (25.0 + 1e-9, 30.0 + 1e-9))
WIND_LIMIT = 30.0       # [m/s], the plant's (flatrate_sim_world_options.wind_speed)
MODEL_ERROR_LIMIT = 0.5  # the plant's bound on each model error fraction
DURATION_RANGE = (0.01, 3600.0)  # [s], the flight runner's
SEED_BASE = 1_000_003   # the plant's seed of flight i: seed * SEED_BASE + i (must fit 64 bits)


@dataclass
class CampaignSpec:
    """What a campaign draws from. Defaults: the envelope of issue 27 part 6."""
    seed: int = 1
    wind_min: float = 0.0            # [m/s]
    wind_max: float = 25.0           # [m/s]
    latency_max: float = 0.05        # [s]
    dropout_fraction: float = 0.25
    failure_fraction: float = 1 / 3  # of the hexacopter flights: a random rotor at a random time
    fault_watch: float = 5.0         # [s] flown at least after a rotor loss (the measured part is extended)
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
    scenario: str             # what sim.fly flies: diagonal (its own waypoints given), or dropout
    event: str = "none"       # rotor-loss, dropout, none
    waypoints: list = field(default_factory=list)
    wind: float = 0.0
    latency: float = 0.0
    model_error: float = 0.0
    fault_rotor: int = -1     # rotor-loss: the rotor (0-based) that stops ...
    fault_fraction: float = 0.0  # ... at this fraction of the path and the hover after it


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
        event = "rotor-loss"
    elif float(r.uniform()) < spec.dropout_fraction:
        event = "dropout"
    else:
        event = "none"
    fault_rotor, fault_fraction = -1, 0.0
    if event == "rotor-loss":  # drawn last: the draws above are those of the earlier campaigns
        fault_rotor = int(r.integers(NUM_ROTORS[vehicle]))
        fault_fraction = float(r.uniform())
    rw = _rng(spec, index, attempt + 1)
    n = int(rw.integers(3, 6))
    lo, hi = np.asarray(spec.box_lo), np.asarray(spec.box_hi)
    w = lo + (hi - lo) * rw.uniform(size=(n, 3))
    # consecutive waypoints at least 0.5 m apart (the planner refuses identical ones)
    for i in range(1, n):
        while np.linalg.norm(w[i] - w[i - 1]) < 0.5:
            w[i] = lo + (hi - lo) * rw.uniform(size=3)
    return Flight(index=index, seed=int(spec.seed) * 1_000_003 + index, vehicle=vehicle, controller=controller,
                  scenario="dropout" if event == "dropout" else "diagonal", event=event,
                  waypoints=np.round(w, 6).tolist(), wind=round(wind, 6), latency=round(latency, 6),
                  model_error=spec.model_error, fault_rotor=fault_rotor, fault_fraction=round(fault_fraction, 6))


def _urdf(vehicle: str) -> str:
    return model(vehicle)


def path_time(flight: Flight, spec: CampaignSpec) -> float:
    """The duration [s] of the flight's planned path, planned as the runner plans it (snap,
    the diagonal scenario's limits, certified above the floor plus its margin). FlatrateError
    when it dips below the floor (the caller redraws)."""
    from . import Trajectory
    return Trajectory.plan(np.asarray(flight.waypoints, dtype=float), cost="snap", vmax=VMAX, amax=AMAX,
                           floor=spec.floor + FLOOR_MARGIN).total_time


def timing(flight: Flight, spec: CampaignSpec) -> tuple:
    """(measured time, fault time) of a flight [s]: the path and `spec.duration` of hover after
    it; a rotor loss at its drawn fraction of that, the measured part then extended to at least
    `spec.fault_watch` after the loss (a spin-up takes seconds to crash). Fault time -1: none."""
    measured = path_time(flight, spec) + spec.duration
    if flight.event != "rotor-loss":
        return measured, -1.0
    t_fault = round(flight.fault_fraction * measured, 6)
    return max(measured, t_fault + spec.fault_watch), t_fault


def _fly(flight: Flight, spec: CampaignSpec, log=None, times=None) -> dict:
    from . import sim
    measured, t_fault = times or timing(flight, spec)
    with tempfile.TemporaryDirectory(prefix="flatrate-campaign-") as tmp:
        wp = Path(tmp) / "waypoints.csv"
        wp.write_text("".join(f"{x:.6f}, {y:.6f}, {z:.6f}\n" for x, y, z in flight.waypoints))
        # duration is the whole measured part (sim.fly's): the path and the hover after it. Until
        # issue 27 part 6 the campaign passed spec.duration here, and measured 2 s of the path only.
        kwargs = dict(urdf=_urdf(flight.vehicle), controller=flight.controller, seed=flight.seed,
                      noise=spec.noise, wind_speed=flight.wind, duration=measured,
                      settle_time=None if spec.settle_time < 0 else spec.settle_time,
                      pose_latency=flight.latency, waypoints=wp, floor=spec.floor, log=log)
        if flight.event == "rotor-loss":
            kwargs.update(fault_rotor=flight.fault_rotor, fault_time=t_fault)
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
    return f"flatrate-campaign replay --seed {spec.seed}{extra} --index {index}"


ROW_KEYS = ("index", "seed", "vehicle", "controller", "scenario", "wind", "latency", "model_error",
            "num_waypoints", "redraws", "status", "crashed", "crash_reason", "rms_position_error",
            "max_position_error", "rms_attitude_error", "max_rotor_saturation", "max_tilt", "altitude_loss",
            "replay")
# Columns added by issue 27 part 6; a CSV of an earlier campaign lacks them (read_rows derives them).
ROW_KEYS_6 = ("event", "fault_rotor", "fault_time", "duration", "descent_time", "final_mode", "outcome")
CSV_KEYS = ROW_KEYS + ROW_KEYS_6


def _complete(r: dict) -> dict:
    """A row of an earlier campaign (without ROW_KEYS_6) with them derived: its event from its
    scenario (rotor-failure: rotor 0 at 2 s), no descent recorded."""
    if "outcome" in r:
        return r
    failure = r["scenario"] == "rotor-failure"
    return {**r, "event": {"rotor-failure": "rotor-loss", "dropout": "dropout"}.get(r["scenario"], "none"),
            "fault_rotor": 0 if failure else -1, "fault_time": 2.0 if failure else -1.0, "duration": math.nan,
            "descent_time": math.nan, "final_mode": "", "outcome": outcome(r["status"], bool(r["crashed"]), "")}


def outcome(status: str, crashed: bool, final_mode: str, internal: bool = False) -> str:
    """How a flight ended: refused (the runner would not fly it: bad input, no plan), error (it
    failed in flight: the library's internal error), crash, descent (it ended in the autopilot's
    controlled descent, kDegradedDescent: landed, not its mission), or ok."""
    if status != "ok":
        return "error" if internal else "refused"
    if crashed:
        return "crash"
    return "descent" if final_mode == "degraded-descent" else "ok"


def run_one(spec: CampaignSpec, index: int) -> dict:
    """Draw and fly flight `index`; a row. A plan below the floor is redrawn (counted); any
    other refusal is a row with status 'error' and its message (never silently dropped)."""
    redraws = 0
    times = (float("nan"), -1.0)
    internal = False
    while True:
        f = draw(spec, index, redraws)
        try:
            times = timing(f, spec)
            m = _fly(f, spec, times=times)
            status, reason = "ok", m.get("crash_reason", "")
            break
        except (FlatrateError, ValueError) as e:  # the library's refusal, or sim.fly's own check
            text = str(e)
            if isinstance(e, FlatrateError) and ("position box" in text or "below the floor" in text) and redraws < 20:
                redraws += 1
                continue
            internal = isinstance(e, FlatrateError) and getattr(e, "status", None) == INTERNAL_ERROR
            m, status, reason = {}, "error", text
            break
    final_mode = m.get("final_mode", "")
    row = {"index": index, "seed": f.seed, "vehicle": f.vehicle, "controller": f.controller,
           "scenario": f.scenario, "wind": f.wind, "latency": f.latency, "model_error": f.model_error,
           "num_waypoints": len(f.waypoints), "redraws": redraws, "status": status,
           "crashed": int(bool(m.get("crashed", False))), "crash_reason": reason or "",
           "replay": replay_command(spec, index), "event": f.event, "fault_rotor": f.fault_rotor,
           "fault_time": times[1], "duration": times[0], "descent_time": m.get("descent_time", float("nan")),
           "final_mode": final_mode,
           "outcome": outcome(status, bool(m.get("crashed", False)), final_mode, internal)}
    for k in ("rms_position_error", "max_position_error", "rms_attitude_error", "max_rotor_saturation",
              "max_tilt", "altitude_loss"):
        row[k] = m.get(k, float("nan"))
    return row


def _run_batch(spec_dict: dict, indices: list) -> list:
    spec = CampaignSpec(**spec_dict)
    return [run_one(spec, i) for i in indices]


def batch_size(n: int, workers: int) -> int:
    """Flights per Dask task: about 4 tasks per worker, so that the last ones finish together,
    between 1 and 32 flights (a flight takes about 0.7 s: a task of 1 s or more keeps the
    scheduler's overhead, a few ms a task, below 1 %)."""
    return max(1, min(32, math.ceil(n / (4 * max(1, workers)))))


class Progress:
    """Flights done: a tqdm bar when `stream` is a terminal and tqdm is installed, else a count
    line at every tenth of the way (and the last); `quiet` shows nothing."""

    def __init__(self, total: int, stream=None, quiet: bool = False):
        self.total, self.done, self.stream, self.quiet = total, 0, stream or sys.stderr, quiet
        self._bar, self._next = None, 0
        if not quiet and getattr(self.stream, "isatty", lambda: False)():
            try:
                from tqdm import tqdm
                self._bar = tqdm(total=total, unit="flight", file=self.stream)
            except ImportError:
                pass

    def update(self, k: int = 1) -> None:
        self.done += k
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.update(k)
        elif self.done >= self._next or self.done == self.total:
            print(f"flatrate-campaign: {self.done}/{self.total} flights", file=self.stream, flush=True)
            self._next = self.done + max(1, self.total // 10)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _client(workers: int, scheduler: str | None, dashboard: bool):
    """A Dask client: on the cluster at `scheduler`, or on a LocalCluster of `workers` one-thread
    processes. ValueError when Dask is missing or the scheduler does not answer."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ValueError("more than one worker needs Dask: pip install 'flatrate[campaign]'") from None
    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError, TypeError) as e:
            raise ValueError(f"no Dask scheduler at {scheduler!r}: {e}") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":8787" if dashboard else None)
    client = Client(cluster)
    if dashboard:
        print(f"flatrate-campaign: Dask dashboard at {client.dashboard_link}", file=sys.stderr, flush=True)
    return client, cluster


def run(spec: CampaignSpec, n: int, *, first: int = 0, workers: int = 1, scheduler: str | None = None,
        batch: int | None = None, progress: Progress | None = None, dashboard: bool = False) -> list:
    """Fly flights first .. first + n - 1. workers = 1 and no scheduler: in this process;
    otherwise on Dask (a LocalCluster of `workers` one-thread processes, or the cluster at
    `scheduler`), in batches of `batch` flights (default: batch_size(n, workers)). Rows sorted
    by index. ValueError for workers < 1, or when Dask is needed and missing."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    progress = progress or Progress(n, quiet=True)
    indices = list(range(first, first + n))
    rows = []
    if workers == 1 and not scheduler:
        for i in indices:
            rows.append(run_one(spec, i))
            progress.update()
    else:
        client, cluster = _client(workers, scheduler, dashboard)
        from dask.distributed import as_completed
        try:
            if scheduler:
                try:
                    client.wait_for_workers(1, timeout=10)
                except (TimeoutError, OSError):
                    raise ValueError(f"the Dask scheduler at {scheduler!r} has no workers (waited 10 s)") from None
            size = batch or batch_size(n, workers if not scheduler else max(1, len(client.scheduler_info()["workers"])))
            sd = asdict(spec)
            futures = [client.submit(_run_batch, sd, indices[i:i + size], pure=False)
                       for i in range(0, len(indices), size)]
            for fut in as_completed(futures):
                part = fut.result()
                rows.extend(part)
                progress.update(len(part))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    progress.close()
    rows.sort(key=lambda r: r["index"])
    return rows


def write_rows(rows: list, path) -> None:
    """The rows as CSV, flushed to the disk; OSError naming the file when any write fails."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=CSV_KEYS)
            w.writeheader()
            for r in map(_complete, rows):
                w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
            fh.flush()
            if path.is_file():
                os.fsync(fh.fileno())
    except OSError as e:
        raise OSError(e.errno, f"cannot write {path}: {e.strerror or e}") from None


def read_rows(path) -> list:
    """The rows of a campaign CSV (write_rows). ValueError naming the file and what is wrong."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as e:
        raise ValueError(f"cannot read {path}: {e.strerror or e}") from None
    except (csv.Error, UnicodeDecodeError) as e:
        raise ValueError(f"{path} is not a campaign CSV: {e}") from None
    if rows and set(ROW_KEYS) - set(rows[0]):
        raise ValueError(f"{path} is not a campaign CSV: no column {', '.join(sorted(set(ROW_KEYS) - set(rows[0])))}")
    for line, r in enumerate(rows, start=2):
        try:
            for k in ("index", "seed", "num_waypoints", "redraws", "crashed"):
                r[k] = int(r[k])
            for k in ("wind", "latency", "model_error", "rms_position_error", "max_position_error",
                      "rms_attitude_error", "max_rotor_saturation", "max_tilt", "altitude_loss"):
                r[k] = float(r[k])
            if "outcome" in r:
                r["fault_rotor"] = int(r["fault_rotor"])
                for k in ("fault_time", "duration", "descent_time"):
                    r[k] = float(r[k])
                if r["outcome"] not in OUTCOMES or r["event"] not in EVENTS:
                    raise ValueError
            else:
                rows[line - 2] = r = _complete(r)
        except (TypeError, ValueError):
            raise ValueError(f"{path}:{line}: a short or damaged row") from None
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
    """The band of a wind speed, "0-5", "5-10", ...; "n/a" for NaN, ">30" above the plant's limit."""
    if w != w:
        return "n/a"
    for lo, hi in WIND_BANDS:
        if lo <= w < hi:
            return f"{lo:.0f}-{hi:.0f}"
    return f">{WIND_BANDS[-1][1]:.0f}"


def _band_order(band: str) -> float:
    """Sort key of a wind band: its lower bound (numbers, not strings: 5-10 before 10-15)."""
    if band == "n/a":
        return math.inf
    return float(band.lstrip(">").split("-")[0]) + (0.5 if band.startswith(">") else 0.0)


def _group(key: tuple, g: list) -> dict:
    """One row of a report table: the flights of a class by outcome, the crash rate over the
    flights flown (ok, crash, descent) with its 95 % Clopper-Pearson interval, and the RMS error
    of the flights that did not crash and have one."""
    n = {o: sum(1 for r in g if r.get("outcome") == o) for o in OUTCOMES}
    flown = n["ok"] + n["crash"] + n["descent"]
    row = dict(key, n=len(g), flown=flown, crashes=n["crash"], descents=n["descent"], refused=n["refused"],
               errors=n["error"])
    if flown:
        row["crash_rate"] = n["crash"] / flown
        row["crash_rate_95"] = list(clopper_pearson(n["crash"], flown))
    e = np.array([r["rms_position_error"] for r in g if r.get("outcome") in ("ok", "descent")
                  and math.isfinite(r["rms_position_error"])])
    if e.size:
        row.update(median=float(np.median(e)), p95=float(np.percentile(e, 95)), max=float(e.max()))
    return row


def _table(rows: list, fields: tuple, order) -> list:
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r[f] if f != "wind" else wind_band(r["wind"]) for f in fields), []).append(r)
    return [_group(tuple(zip(fields, k)), groups[k]) for k in sorted(groups, key=order)]


def summarize(rows: list) -> dict:
    """The campaign's numbers. Outcomes (OUTCOMES): ok, crash, descent (ended in the autopilot's
    controlled descent), refused (not flown: the runner refused it before take-off), error (failed
    in flight). The crash rate (95 % Clopper-Pearson interval) is over the flights flown (ok,
    crash, descent); descents and refusals are counted apart and are never successes. Tables: per
    controller x vehicle x wind band (`groups`; bands by number), per event class (`events`:
    rotor-loss, dropout, none) and per event x vehicle x controller (`event_groups`); each row
    with n, flown, crashes, the interval, descents, refused, errors, and the RMS error's median,
    95th percentile and max over the flights that did not crash and have an error (a flight that
    crashed before its measured part has none: NaN)."""
    rows = [_complete(r) for r in rows]
    total = _group((), rows) if rows else {"n": 0, "flown": 0, "crashes": 0, "descents": 0, "refused": 0, "errors": 0}
    out = {"flights": len(rows), "flown": total["flown"], "errors": total["refused"] + total["errors"],
           "refused": total["refused"], "failed_in_flight": total["errors"], "crashes": total["crashes"],
           "descents": total["descents"], "redraws": sum(r["redraws"] for r in rows)}
    if "crash_rate" in total:
        out["crash_rate"], out["crash_rate_95"] = total["crash_rate"], total["crash_rate_95"]
    ev = {e: i for i, e in enumerate(EVENTS)}
    out["groups"] = _table(rows, ("controller", "vehicle", "wind"), lambda k: (k[0], k[1], _band_order(k[2])))
    out["events"] = _table(rows, ("event",), lambda k: ev.get(k[0], 9))
    out["event_groups"] = _table(rows, ("event", "vehicle", "controller"), lambda k: (ev.get(k[0], 9), k[1], k[2]))
    return out


def _markdown(table: list, fields: tuple) -> list:
    head = " | ".join({"wind": "wind [m/s]"}.get(f, f) for f in fields)
    lines = [f"| {head} | n | flown | crashes | crash rate (95 % CP) | descents | refused | errors | "
             f"RMS median [cm] | 95th [cm] | max [cm] |", "|" + "---|" * (len(fields) + 10)]
    for g in table:
        def cm(k):
            return f"{100 * g[k]:.2f}" if k in g else "-"
        rate = "-"
        if "crash_rate" in g:
            lo, hi = g["crash_rate_95"]
            rate = f"{100 * g['crash_rate']:.1f} % [{100 * lo:.2f}, {100 * hi:.2f}]"
        keys = " | ".join(str(g[f]) for f in fields)
        lines.append(f"| {keys} | {g['n']} | {g['flown']} | {g['crashes']} | {rate} | {g['descents']} | "
                     f"{g['refused']} | {g['errors']} | {cm('median')} | {cm('p95')} | {cm('max')} |")
    return lines


def report_text(s: dict) -> str:
    """The summary as text: totals, the crash rate, and the markdown tables (per controller x
    vehicle x wind band, per event class, per event x vehicle x controller)."""
    lines = [f"flights {s['flights']}, flown {s['flown']}, crashes {s['crashes']}, controlled descents "
             f"{s.get('descents', 0)}, refused before take-off {s.get('refused', s['errors'])}, failed in flight "
             f"{s.get('failed_in_flight', 0)}, plans redrawn for the floor {s['redraws']}"]
    if "crash_rate" in s:
        lo, hi = s["crash_rate_95"]
        lines.append(f"crash rate {100 * s['crash_rate']:.3f} % of the flights flown (95 % Clopper-Pearson "
                     f"{100 * lo:.3f} - {100 * hi:.3f} %)")
    for title, key, fields in (("per controller x vehicle x wind band", "groups", ("controller", "vehicle", "wind")),
                               ("per event class", "events", ("event",)),
                               ("per event x vehicle x controller", "event_groups", ("event", "vehicle", "controller"))):
        if key in s:
            lines += ["", title, ""] + _markdown(s[key], fields)
    return "\n".join(lines)


def figure(rows: list, path):
    """RMS error against wind, one panel per controller, all panels on the same axes (x: crashed;
    a crash with no measured error is drawn at the bottom of the axis)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    flown = [r for r in rows if r["status"] == "ok"]
    fig, axes = plt.subplots(1, len(CONTROLLERS), figsize=(4 * len(CONTROLLERS), 3.6), sharex=True, sharey=True)
    for ax, c in zip(np.atleast_1d(axes), CONTROLLERS):
        for v in VEHICLES:
            g = [r for r in flown if r["controller"] == c and r["vehicle"] == v]
            ok = [r for r in g if not r["crashed"] and math.isfinite(r["rms_position_error"])]
            ax.scatter([r["wind"] for r in ok], [100 * r["rms_position_error"] for r in ok], s=8, label=v)
            bad = [r for r in g if r["crashed"]]
            if bad:
                ax.scatter([r["wind"] for r in bad],
                           [100 * max(r["rms_position_error"], 1e-3) if math.isfinite(r["rms_position_error"])
                            else 1e-1 for r in bad],
                           marker="x", color="k", s=20)
        ax.set_title(c)
        ax.set_xlabel("wind [m/s]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("RMS position error [cm] (x: crashed)")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.tight_layout()
    # Rendered in memory and written here: matplotlib's own writer lets a failed write pass
    # (a full disk gave a truncated file and exit 0).
    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".").lower() or "png", dpi=120)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        fh.write(buf.getvalue())
    return fig


# --- command line -------------------------------------------------------------------------------
class UsageError(Exception):
    """A bad option: exit 2 with one line."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: one line, exit 2, like ours
        raise UsageError(message)


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return v


def _spec_from(args, last_index: int) -> CampaignSpec:
    """The spec of the options, every one checked (UsageError naming the option and its range)."""
    def names(text, allowed, what):
        got = tuple(x for x in text.split(",") if x)
        bad = [x for x in got if x not in allowed]
        if not got or bad:
            raise UsageError(f"unknown {what} {', '.join(bad) or repr(text)} (valid: {', '.join(allowed)})")
        return got
    if not 0 <= args.seed <= ((1 << 64) - 1 - last_index) // SEED_BASE:
        raise UsageError(f"--seed must be in 0..{((1 << 64) - 1 - last_index) // SEED_BASE} (the plant's seeds "
                         f"seed * {SEED_BASE} + index fit 64 bits), got {args.seed}")
    if not 0.0 <= args.wind_min <= args.wind_max <= WIND_LIMIT:
        raise UsageError(f"need 0 <= --wind-min <= --wind-max <= {WIND_LIMIT:g} m/s, got {args.wind_min:g}, "
                         f"{args.wind_max:g}")
    if not 0.0 <= args.model_error <= MODEL_ERROR_LIMIT:
        raise UsageError(f"--model-error must be in [0, {MODEL_ERROR_LIMIT:g}] (a fraction), got {args.model_error:g}")
    if not DURATION_RANGE[0] <= args.duration <= DURATION_RANGE[1]:
        raise UsageError(f"--duration must be in [{DURATION_RANGE[0]:g}, {DURATION_RANGE[1]:g}] s, got {args.duration:g}")
    if not spec_floor_ok(args.floor):
        raise UsageError(f"--floor must be below the waypoint box's bottom ({CampaignSpec.box_lo[2]:g} m) by more than "
                         f"the floor margin ({FLOOR_MARGIN:g} m), got {args.floor:g}")
    return CampaignSpec(seed=args.seed, wind_min=args.wind_min, wind_max=args.wind_max, model_error=args.model_error,
                        floor=args.floor, duration=args.duration,
                        vehicles=names(args.vehicles, VEHICLES, "vehicle"),
                        controllers=names(args.controllers, CONTROLLERS, "controller"))


# The reference keeps this much above the floor (flatrate.sim.fly's default floor_margin).
FLOOR_MARGIN = 0.3


def spec_floor_ok(floor: float) -> bool:
    """A floor the draws can keep: the floor plus its margin below the lowest waypoint the box allows."""
    return floor + FLOOR_MARGIN < CampaignSpec.box_lo[2]


def _parser() -> _Parser:
    p = _Parser(prog="flatrate-campaign", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    for name, what in (("run", "fly a campaign, write its CSV and print its report"),
                       ("replay", "fly one flight of a campaign again")):
        q = sub.add_parser(name, help=what, description=what)
        q.add_argument("--seed", type=int, default=1, help="campaign seed (default 1)")
        q.add_argument("--wind-min", type=_finite, default=0.0, help="lowest steady wind [m/s] (default 0)")
        q.add_argument("--wind-max", type=_finite, default=CampaignSpec.wind_max,
                       help=f"highest steady wind [m/s] (default {CampaignSpec.wind_max:g}, at most {WIND_LIMIT:g})")
        q.add_argument("--vehicles", default=",".join(VEHICLES), help=f"comma-separated (default {','.join(VEHICLES)})")
        q.add_argument("--controllers", default=",".join(CONTROLLERS),
                       help=f"comma-separated (default {','.join(CONTROLLERS)})")
        q.add_argument("--model-error", type=_finite, default=0.0,
                       help=f"largest model error, a fraction (default 0, at most {MODEL_ERROR_LIMIT:g})")
        q.add_argument("--floor", type=_finite, default=0.5, help="the reference stays above it [m] (default 0.5)")
        q.add_argument("--duration", type=_finite, default=2.0,
                       help=f"hover measured after the trajectory [s] (default 2, {DURATION_RANGE[0]:g}..{DURATION_RANGE[1]:g})")
    r = sub.choices["run"]
    r.add_argument("-n", type=int, default=100, help="number of flights (default 100)")
    r.add_argument("--first", type=int, default=0, help="index of the first flight (default 0)")
    r.add_argument("--workers", type=int, default=1,
                   help="1 (default): serial, in this process; more: a Dask LocalCluster of that many processes")
    r.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://host:port)")
    r.add_argument("--dashboard", action="store_true", help="start the Dask dashboard (:8787) and print its link")
    r.add_argument("--quiet", action="store_true", help="no progress display")
    r.add_argument("--out", default="out/campaign.csv", help="the CSV of the flights (default out/campaign.csv)")
    rp = sub.choices["replay"]
    rp.add_argument("--index", type=int, required=True, help="the flight's index (>= 0)")
    rp.add_argument("--log", default=None, help="write the flight's CSV log here")
    rep = sub.add_parser("report", help="the report of a campaign CSV", description="the report of a campaign CSV")
    rep.add_argument("csv", nargs="+", help="one or more campaign CSVs (e.g. the parts of a run split with --first), reported as one")
    rep.add_argument("--figure", default=None, help="write the error-against-wind figure here (PNG, PDF, ...)")
    return p


def _check_run_args(args) -> None:
    if args.n < 1:
        raise UsageError(f"-n must be >= 1, got {args.n}")
    if args.first < 0:
        raise UsageError(f"--first must be >= 0, got {args.first}")
    if args.workers < 1:
        raise UsageError(f"--workers must be >= 1 (1: serial), got {args.workers}")
    if args.scheduler is not None and "://" not in args.scheduler:
        raise UsageError(f"--scheduler must be an address such as tcp://host:8786, got {args.scheduler!r}")
    if (args.workers > 1 or args.scheduler) and not _have_dask():
        raise UsageError(f"{'--scheduler' if args.scheduler else f'--workers {args.workers}'} needs Dask: "
                         f"pip install 'flatrate[campaign]'")


def _have_dask() -> bool:
    try:
        import dask.distributed  # noqa: F401
        return True
    except ImportError:
        return False


def _run_cli(args) -> int:
    _check_run_args(args)
    spec = _spec_from(args, args.first + args.n - 1)
    _check_library()
    out = Path(args.out)
    try:  # before flying: a folder that cannot be written is known at once
        out.parent.mkdir(parents=True, exist_ok=True)
        with open(out, "a"):
            pass
    except OSError as e:
        raise UsageError(f"cannot write --out {args.out}: {e.strerror or e}") from None
    workers = args.workers
    print(f"flatrate-campaign: {args.n} flights, "
          + (f"on the Dask scheduler {args.scheduler}" if args.scheduler else
             "serial" if workers == 1 else f"{workers} Dask workers, {batch_size(args.n, workers)} flights a task"),
          file=sys.stderr, flush=True)
    t0 = time.monotonic()
    try:
        rows = run(spec, args.n, first=args.first, workers=workers, scheduler=args.scheduler,
                   progress=Progress(args.n, quiet=args.quiet), dashboard=args.dashboard)
    except ValueError as e:
        raise UsageError(str(e)) from None
    dt = time.monotonic() - t0
    write_rows(rows, out)
    s = summarize(rows)
    print(report_text(s))
    print(f"{len(rows)} flights in {dt:.1f} s: {len(rows) / dt:.3f} flights/s -> {args.out}")
    if s["errors"]:
        first = next(r for r in rows if r["status"] != "ok")
        print(f"flatrate-campaign: {s['errors']} of {len(rows)} flights ended in an error (the first, flight "
              f"{first['index']}: {first['crash_reason']})", file=sys.stderr)
        return 1
    return 0


def _check_library() -> None:
    from . import sim
    try:
        sim.library()
    except OSError as e:
        raise UsageError(str(e)) from None


def main(argv=None) -> int:
    """flatrate-campaign: run / replay / report (--help). Exit 0, 1 when a flight or a write
    failed, 2 for a bad option (one line on stderr)."""
    try:
        code = _main(argv)
        sys.stdout.flush()
        return code
    except UsageError as e:
        print(f"flatrate-campaign: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a write that failed: a full disk, a closed pipe
        print(f"flatrate-campaign: {e.strerror or e}{': ' + str(e.filename) if e.filename else ''}", file=sys.stderr)
        _drop_stdout()
        return 1


def _drop_stdout() -> None:
    """After a failed write to stdout: what is still buffered goes nowhere, so that the
    interpreter's own flush at exit cannot fail a second time (and turn the exit code to 120)."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def _main(argv) -> int:
    args = _parser().parse_args(argv)
    if args.cmd == "run":
        return _run_cli(args)
    if args.cmd == "replay":
        if args.index < 0:
            raise UsageError(f"--index must be >= 0, got {args.index}")
        spec = _spec_from(args, args.index)
        _check_library()
        row = run_one(spec, args.index)
        f = draw(spec, args.index, row["redraws"])
        print({**asdict(f), **row})
        if args.log:
            _fly(f, spec, log=args.log)
        return 0 if row["status"] == "ok" else 1
    try:
        rows = [r for path in args.csv for r in read_rows(path)]
    except ValueError as e:
        raise UsageError(str(e)) from None
    s = summarize(rows)
    print(report_text(s))
    if args.figure:
        figure(rows, args.figure)
    return 1 if s["errors"] else 0


if __name__ == "__main__":
    sys.exit(main())
