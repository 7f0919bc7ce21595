"""Monte Carlo robustness: every registered law against a mismatched plant, gusty wind, IMU noise and
rotor lag, flown on the seed scenario in the compiled simulator.

Run k of a sweep is a pure function of (seed, k): `draw(settings, k, quad)` gives the true plant
(m, Ixx, Iyy, Izz, b, d each uniform within +-mismatch of the controller's model, which keeps the
nominal values), the rotor time constant (uniform 0..tau_max), the wind (codegen/robust/wind.py) and the
IMU bias and noise sequence. Every law flies the same draw k (common random numbers), and every
value is drawn whatever the flags, so turning the wind on does not change run k's plant.

A sweep is a list of independent picklable `Job`s; `run_job` flies one and returns a JSON-able
record. Executors: the local multiprocessing pool (default; each worker builds each law once and
loads the native flight from the disk cache) or dask.distributed. Records are appended to
runs.jsonl as they finish; a rerun with the same settings skips what is already there.

A run succeeds when the flight is finite, converged (codegen/sim/metrics.py: inside 5 cm for 1 s),
never held a rotor at its speed limit for more than 1 s continuously, and its tilt stayed within
the tilt the cascade may command: phi_d and theta_d are each clamped to max_tilt_deg, so the
largest commanded tilt is acos(cos^2 max_tilt_deg) (47.9 deg for the default 35 deg).
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Iterator

import numpy as np

from quadgen.codegen.robust import wind as windmod
from quadgen.codegen.laws import registry
from quadgen.codegen.model.params import Config, load_config
from quadgen.codegen.sim import ROTOR_LAG_MIN
from quadgen.errors import ConfigError, ToolchainError

MISMATCHED = ("m", "Ixx", "Iyy", "Izz", "b", "d")
TAU_ROTOR_MAX = 0.040   # s, rotor time constant drawn uniform in [0, TAU_ROTOR_MAX]
# A drawn time constant below the plant's shortest (sim.ROTOR_LAG_MIN, 0.4 ms) is flown as tau = 0
# (rotors follow their command): a flight with tau = 30 us diverged for every law.
TAU_ROTOR_MIN = ROTOR_LAG_MIN
SATURATION_HOLD = 1.0   # s: a rotor at its limit longer than this continuously is a failure
RUNS_FILE, SUMMARY_FILE, TABLE_FILE, BOXPLOT_FILE = "runs.jsonl", "summary.json", "robust_table.md", "robust_boxplot.png"


@dataclass(frozen=True)
class ImuNoise:
    """IMU errors on what the law sees (an MPU-6050 class sensor after the attitude estimator).
    White noise per controller tick plus a constant bias per run, uniform in +-bias."""

    angle_sigma_deg: float = 0.2   # phi, theta, psi
    angle_bias_deg: float = 0.5
    rate_sigma_dps: float = 0.5    # dphi, dtheta, dpsi
    rate_bias_dps: float = 0.2


@dataclass(frozen=True)
class Settings:
    """Everything that decides the draws and the flights (and so the resume key)."""

    mismatch: float = 0.2
    wind: float = 0.0             # m/s, mean wind at 20 ft (0: no wind, no turbulence, no gusts)
    noise: bool = False
    seed: int = 0
    duration: float | None = None  # s (None: the scenario's, 60 s for seed)
    tau_max: float = TAU_ROTOR_MAX
    params: str | None = None      # TOML configuration (None: the bundled OS4)
    scenario: str = "seed"
    imu: ImuNoise = field(default_factory=ImuNoise)


def _finite(name: str, value, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False, hi_open: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ConfigError(f"{name} must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
    if hi is not None and (v >= hi if hi_open else v > hi):
        raise ConfigError(f"{name} must be {'<' if hi_open else '<='} {hi:g}, got {v:g}")
    return v


def _integer(name: str, value, lo: int) -> int:
    try:
        v = int(str(value).strip())
    except ValueError:
        raise ConfigError(f"{name} must be a whole number, got {value!r}") from None
    if v < lo:
        raise ConfigError(f"{name} must be >= {lo}, got {v}")
    return v


def make_settings(*, mismatch=0.2, wind=0.0, noise=False, seed=0, duration=None, tau_max=TAU_ROTOR_MAX,
                  params=None, scenario="seed") -> Settings:
    """Validated Settings (ConfigError naming the option otherwise)."""
    return Settings(
        mismatch=_finite("--mismatch", mismatch, 0.0, 1.0, hi_open=True),
        wind=_finite("--wind", wind, 0.0, 100.0),
        noise=bool(noise),
        seed=_integer("--seed", seed, 0),
        duration=None if duration is None else _finite("--duration", duration, 0.0, 3600.0, lo_open=True),
        tau_max=_finite("--rotor-lag", tau_max, 0.0, 1.0),
        params=None if params is None else str(params),
        scenario=scenario,
    )


def parse_runs(value) -> int:
    return _integer("--runs", value, 1)


def parse_workers(value) -> int:
    if value is None:
        return os.cpu_count() or 1
    return _integer("--workers", value, 1)


def parse_executor(value: str) -> str:
    """'local' or 'dask://HOST:PORT' (returned as the scheduler address tcp://HOST:PORT)."""
    if value in (None, "", "local"):
        return "local"
    if value.startswith("dask://"):
        hostport = value[len("dask://"):]
        host, _, port = hostport.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ConfigError(f"--executor {value!r}: give dask://HOST:PORT (the scheduler's address)")
        return f"tcp://{hostport}"
    raise ConfigError(f"--executor {value!r}: choose local or dask://HOST:PORT")


def selected(law: str) -> tuple[str, ...]:
    """The law names of --law (all, a name, or a law file's path); LawError if unknown."""
    return registry.selected(law)


# --- the draw ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Draw:
    run: int
    factors: dict          # true / nominal, per MISMATCHED key
    plant: dict            # the true plant's [quad] values
    tau_rotor: float       # s
    wind: windmod.WindDraw
    imu_bias: tuple        # (6,) on phi, theta, psi [rad], dphi, dtheta, dpsi [rad/s]
    noise_seed: int

    def describe(self) -> dict:
        """The draw's values for a record (what to look at when a run fails)."""
        return {
            **{k: self.plant[k] for k in MISMATCHED},
            "factors": {k: round(v, 6) for k, v in self.factors.items()},
            "tau_rotor_ms": self.tau_rotor * 1e3,
            "wind_mps": self.wind.speed,
            "wind_heading_deg": math.degrees(self.wind.heading),
            "gusts": [{"start_s": g.start, "length_s": g.length, "peak_mps": g.amplitude,
                       "heading_deg": math.degrees(g.heading)} for g in self.wind.gusts],
            "imu_bias": list(self.imu_bias),
        }


def draw(settings: Settings, run: int, quad: dict[str, float], duration: float) -> Draw:
    """The draw of run `run`: a pure function of (settings.seed, run); within the bounds."""
    rng = np.random.default_rng([settings.seed, run])
    unit = rng.uniform(-1.0, 1.0, len(MISMATCHED))      # always drawn, scaled by the mismatch
    factors = {k: 1.0 + settings.mismatch * float(u) for k, u in zip(MISMATCHED, unit)}
    tau = settings.tau_max * float(rng.uniform(0.0, 1.0))
    tau = 0.0 if tau < TAU_ROTOR_MIN else tau
    wind = windmod.draw_wind(rng, settings.wind, duration)
    imu = settings.imu
    bias_hi = np.radians([imu.angle_bias_deg] * 3 + [imu.rate_bias_dps] * 3)
    bias = tuple(float(b) for b in bias_hi * rng.uniform(-1.0, 1.0, 6))
    plant = dict(quad)
    for k, f in factors.items():
        plant[k] = quad[k] * f
    return Draw(run=run, factors=factors, plant=plant, tau_rotor=tau, wind=wind, imu_bias=bias,
                noise_seed=int(rng.integers(2 ** 63)))


def imu_noise(d: Draw, n: int, imu: ImuNoise) -> np.ndarray:
    """(n, 12) added to the state the law sees: bias + white noise on angles and rates."""
    rng = np.random.default_rng(d.noise_seed)
    out = np.zeros((n, 12))
    sigma = np.radians([imu.angle_sigma_deg] * 3 + [imu.rate_sigma_dps] * 3)
    out[:, 6:] = np.asarray(d.imu_bias) + sigma * rng.standard_normal((n, 6))
    return out


# --- one job ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Job:
    settings: Settings
    key: str
    law: str
    run: int
    spec: str = ""   # what a worker builds the law from: its name, or its file (registry.spec)


_LAWS: dict[tuple, object] = {}


def _config(params: str | None) -> Config:
    key = ("config", params)
    if key not in _LAWS:
        _LAWS[key] = load_config(params)
    return _LAWS[key]  # type: ignore[return-value]


def _law(name: str, params: str | None):
    """Each process builds each law once (the native flight then comes from the disk cache)."""
    key = ("law", name, params)
    if key not in _LAWS:
        from quadgen.codegen.laws import build_law
        registry.record(name)  # a law file first: its [gains.<law>] section is then known to the config
        _LAWS[key] = build_law(name, _config(params))
    return _LAWS[key]


def longest_run(flags: np.ndarray) -> int:
    """Length of the longest run of consecutive True values."""
    if not flags.any():
        return 0
    padded = np.concatenate([[0], flags.astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(padded))
    return int(np.max(edges[1::2] - edges[0::2]))


def tilt_limit_deg(cfg: Config) -> float:
    """The largest tilt the cascade commands: phi_d, theta_d each clamped to max_tilt_deg."""
    c = math.cos(math.radians(cfg.controller["max_tilt_deg"]))
    return math.degrees(math.acos(c * c))


def fly(settings: Settings, law_name: str, run: int):
    """Fly run `run` of `law_name`; (flight, draw). The law is built once per process."""
    from quadgen.codegen.sim.scenarios import make_scenario
    from quadgen.codegen.sim import plant_param_vector, simulate

    law = _law(law_name, settings.params)
    scenario = make_scenario(settings.scenario)
    duration = scenario.duration if settings.duration is None else settings.duration
    n = int(round(duration * law.ctrl_rate))
    t = np.arange(n) / law.ctrl_rate
    d = draw(settings, run, law.config.quad, duration)
    noise = imu_noise(d, n, settings.imu) if settings.noise else np.zeros((n, 12))
    external = windmod.wind_disturbance(d.wind, t)
    flight = simulate(law, scenario, duration, plant_params=plant_param_vector(d.plant, d.tau_rotor),
                      noise=noise, external=external)
    return flight, d


def evaluate(flight, cfg: Config) -> tuple[dict, list[str]]:
    """Metrics of a Monte Carlo flight and the reasons it failed (empty: success)."""
    from quadgen.codegen.sim.metrics import compute_metrics, position_error

    with np.errstate(invalid="ignore", over="ignore"):
        m = compute_metrics(flight)
        w2 = flight.command[:, 6:10]
        q = cfg.quad
        lo, hi = q["omega_min"] ** 2, q["omega_max"] ** 2
        saturated = np.any((w2 <= lo * (1 + 1e-9)) | (w2 >= hi * (1 - 1e-9)), axis=1)
        m["longest_saturation_s"] = longest_run(saturated) / flight.ctrl_rate
        after = flight.t > flight.settle_time
        err = position_error(flight)
        for i, axis in enumerate("xyz"):
            m[f"mean_{axis}"] = float(np.mean(err[after, i])) if after.any() else math.nan
    limit = tilt_limit_deg(cfg)
    reasons = []
    if m["finite"] != 1.0:
        reasons.append("diverged (non-finite state)")
    else:
        if math.isnan(m["converge_time"]):
            worst = max(m["rms_x"], m["rms_y"], m["rms_z"])
            reasons.append(f"never converged within 5 cm (worst axis rms {worst * 100:.1f} cm, "
                           f"mean z offset {m['mean_z'] * 100:+.1f} cm)")
        if m["longest_saturation_s"] > SATURATION_HOLD:
            reasons.append(f"rotors saturated {m['longest_saturation_s']:.2f} s continuously (limit {SATURATION_HOLD:g} s)")
        if not m["peak_tilt_deg"] <= limit:
            reasons.append(f"tilt reached {m['peak_tilt_deg']:.1f} deg (limit {limit:.1f} deg)")
    return m, reasons


def _clean(value):
    """JSON-safe: non-finite floats become None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def run_job(job: Job) -> dict:
    """Fly one job; the record appended to runs.jsonl."""
    start = time.perf_counter()
    flight, d = fly(job.settings, job.spec or job.law, job.run)
    metrics, reasons = evaluate(flight, _config(job.settings.params))
    return _clean({"key": job.key, "law": job.law, "run": job.run, "ok": not reasons, "reasons": reasons,
                   "metrics": metrics, "draw": d.describe(), "seconds": time.perf_counter() - start})


# --- the sweep -------------------------------------------------------------------------------


DRAW_VERSION = 2  # bump when the draw or the flight of a run k changes meaning (old records are then not reused)


def _model_constants() -> dict:
    return {"version": DRAW_VERSION, "tau_min": TAU_ROTOR_MIN, "saturation_hold": SATURATION_HOLD,
            "wind": [windmod.REFERENCE_ALTITUDE, windmod.AIR_DENSITY, windmod.DRAG_AREA, windmod.GUST_PERIOD,
                     windmod.GUST_LENGTH, windmod.GUST_AMPLITUDE]}


def settings_key(settings: Settings, cfg: Config) -> str:
    """What makes two runs k the same run: the settings and the configuration's values."""
    payload = {"settings": {**asdict(settings), "params": None}, "model": _model_constants(),
               "config": {"quad": cfg.quad, "controller": cfg.controller, "gains": cfg.gains,
                          "envelope": cfg.envelope}}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=list).encode()).hexdigest()[:16]


def read_records(path: Path, key: str | None = None) -> list[dict]:
    """The records in runs.jsonl (a truncated last line from an interrupted sweep is ignored)."""
    records = []
    if not path.exists():
        return records
    with open(path, encoding="utf-8") as handle:
        for line in handle:
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(rec, dict) and (key is None or rec.get("key") == key):
                records.append(rec)
    return records


def plan(settings: Settings, laws: Iterable[str], runs: int, done: set[tuple[str, int]], key: str) -> list[Job]:
    """The jobs still to fly, run by run (each run's laws together)."""
    return [Job(settings, key, law, k, registry.spec(law)) for k in range(runs) for law in laws if (law, k) not in done]


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent, which stops the pool (no traceback per worker)."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _local(jobs: list[Job], workers: int) -> Iterator[dict]:
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            yield run_job(job)
        return
    import multiprocessing as mp
    ctx = mp.get_context("spawn")  # no fork of a process holding loaded native libraries
    pool = ctx.Pool(min(workers, len(jobs)), initializer=_ignore_sigint)
    try:
        yield from pool.imap_unordered(run_job, jobs, chunksize=1)
        pool.close()
    finally:
        pool.terminate()
        pool.join()


def _dask(jobs: list[Job], address: str) -> Iterator[dict]:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise ToolchainError("--executor dask://...: dask.distributed is not installed; "
                             "pip install 'quadgen[dask]' or use --executor local") from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise ToolchainError(f"--executor: cannot reach the dask scheduler at {address} ({exc})") from None
    try:
        futures = client.map(run_job, jobs, pure=False)
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.close()


def check_executor(address: str) -> None:
    """Fail early (before anything is written) if the executor cannot be used."""
    if address != "local":
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            raise ToolchainError("--executor dask://...: dask.distributed is not installed; "
                                 "pip install 'quadgen[dask]' or use --executor local") from None


class Progress:
    """One updating line on stderr: done/total, bar, rate, ETA, failures."""

    def __init__(self, total: int, stream=None, every: float | None = None):
        self.total, self.done, self.failed = total, 0, 0
        self.stream = sys.stderr if stream is None else stream
        self.start = self.last = time.monotonic()
        if every is None:  # redraw 5 times a second on a terminal, every 2 s into a log file
            every = 0.2 if getattr(self.stream, "isatty", lambda: False)() else 2.0
        self.every = every
        self.draw(force=True)

    def update(self, record: dict) -> None:
        self.done += 1
        self.failed += 0 if record.get("ok") else 1
        self.draw(force=self.done == self.total)

    def draw(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self.last < self.every:
            return
        self.last = now
        elapsed = now - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(30 * frac)
        eta_s = "--:--" if not math.isfinite(eta) else f"{int(eta) // 60:02d}:{int(eta) % 60:02d}"
        self.stream.write(f"\rrobust {self.done}/{self.total} [{bar:<30}] {100 * frac:3.0f}% "
                          f"{rate:5.1f} runs/s ETA {eta_s} failed {self.failed} ")
        self.stream.flush()

    def close(self) -> None:
        if self.done != self.total:
            self.draw(force=True)
        self.stream.write("\n")
        self.stream.flush()


def warm_up(laws: Iterable[str], settings: Settings) -> None:
    """Build each law's native flight once in this process, so parallel workers only load it."""
    from quadgen.codegen.sim.scenarios import make_scenario
    from quadgen.codegen.sim import _compiled_flight
    for name in laws:
        law = _law(name, settings.params)
        sc = make_scenario(settings.scenario)
        duration = sc.duration if settings.duration is None else settings.duration
        _compiled_flight(law, int(round(duration * law.ctrl_rate)), False)


def sweep(settings: Settings, laws: tuple[str, ...], runs: int, out: Path, *, workers: int = 1,
          executor: str = "local", progress: bool = True,
          on_record: Callable[[dict], None] | None = None) -> dict:
    """Fly the runs not yet in out/runs.jsonl, append each record as it finishes, then write the
    summary, table and box plot. Returns the summary."""
    cfg = _config(settings.params)
    key = settings_key(settings, cfg)
    out = Path(out)
    runs_path = out / RUNS_FILE
    for name in laws:  # a law that cannot be built (e.g. an LQI design that fails) stops us here,
        _law(name, settings.params)  # before anything is written
    done = {(r["law"], r["run"]) for r in read_records(runs_path, key)}
    jobs = plan(settings, laws, runs, done, key)
    out.mkdir(parents=True, exist_ok=True)
    if jobs and executor == "local" and workers > 1:
        warm_up(laws, settings)
    bar = Progress(len(jobs)) if progress and jobs else None
    if jobs:
        stream = _local(jobs, workers) if executor == "local" else _dask(jobs, executor)
        with contextlib.closing(stream), open(runs_path, "a+", encoding="utf-8") as handle:
            handle.seek(0, os.SEEK_END)
            if handle.tell() > 0:
                handle.seek(handle.tell() - 1)
                if handle.read(1) != "\n":
                    handle.write("\n")  # an interrupted write left half a line: start afresh
            try:
                for rec in stream:
                    handle.write(json.dumps(rec) + "\n")
                    handle.flush()
                    if bar:
                        bar.update(rec)
                    if on_record:
                        on_record(rec)
            finally:
                if bar:
                    bar.close()
    records = {(r["law"], r["run"]): r for r in read_records(runs_path, key) if r["law"] in laws and r["run"] < runs}
    from quadgen.codegen.robust.report import summarise, write_reports
    summary = summarise(list(records.values()), laws, runs, settings, cfg, key)
    write_reports(summary, list(records.values()), out)
    return summary
