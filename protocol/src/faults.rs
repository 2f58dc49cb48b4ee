//! Fault injection from the scenario's `[faults]` table (issue 8): drop, delay or jitter a message stream, freeze a
//! control surface, add sensor noise to the state the controller sees.
//!
//! The faults are applied at the consumer side by wrappers around the cores ([`FaultyDynamics`], [`FaultyAero`],
//! [`FaultyController`]), before the library sees its input. The loops (lockstep, real time, in-process) are not
//! touched, so a fault acts the same in all three. The time base is the messages' simulated time (`sim_time_ns`,
//! integer ns) and every random draw comes from a [`SplitMix64`] seeded from `faults.seed` and the stream's name, so
//! a lockstep run with faults is as deterministic as one without: same seed, same bytes. Without a `[faults]`
//! table the wrappers call straight through (the trajectory is byte-identical to an unwrapped run).
//!
//! Stream model: a sample arriving at sim time `t` is lost with the window's drop probability, or else becomes
//! deliverable at `t + delay + jitter` (jitter uniform in `[0, jitter]`, and never before the previous sample's
//! delivery: no reordering). At each call the consumer sees the newest deliverable sample; until a newer one is
//! deliverable it keeps the last one delivered. The stream's first sample is always delivered at once: it is the
//! consumer's starting value (as the tick-0 exchange of both time modes).

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::lockstep::{AeroCore, ControllerCore, CoreError, DynamicsCore};
use crate::messages::{FlapCommand, Forces, MAX_SURFACES, Message, Role, State};
use crate::scenario::Scenario;
use crate::schedule::Schedule;

// ------------------------------------------------------------------------------------------------ random numbers

/// SplitMix64 (Steele, Lea & Flood, "Fast splittable pseudorandom number generators", OOPSLA 2014): a Weyl
/// sequence through a 64-bit finaliser. Small, fast, passes BigCrush, and trivially reproducible in any language.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
    spare_normal: Option<f64>,
}

impl SplitMix64 {
    pub fn new(seed: u64) -> SplitMix64 {
        SplitMix64 { state: seed, spare_normal: None }
    }

    /// A generator for one purpose (a stream, the noise), independent of the others: the seed mixed with the
    /// FNV-1a hash of the purpose's name, so adding a fault to one stream leaves every other sequence unchanged.
    pub fn for_purpose(seed: u64, purpose: &str) -> SplitMix64 {
        let mut m = SplitMix64::new(seed ^ crate::schema::fnv1a64(purpose.as_bytes()));
        SplitMix64::new(m.next_u64())
    }

    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1), 53 bits.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal, Box-Muller (both values of a pair are used, in order).
    #[inline]
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        let u1 = 1.0 - self.uniform(); // (0, 1]: ln is finite
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare_normal = Some(r * s);
        r * c
    }
}

// ------------------------------------------------------------------------------------------------ configuration

/// The four message streams a fault can act on, named as in `[faults.stream.<name>]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultStream {
    StateToAero,
    StateToController,
    FlapsToAero,
    ForcesToDynamics,
}

impl FaultStream {
    pub const ALL: [FaultStream; 4] =
        [FaultStream::StateToAero, FaultStream::StateToController, FaultStream::FlapsToAero, FaultStream::ForcesToDynamics];

    pub fn name(self) -> &'static str {
        match self {
            FaultStream::StateToAero => "state_to_aero",
            FaultStream::StateToController => "state_to_controller",
            FaultStream::FlapsToAero => "flaps_to_aero",
            FaultStream::ForcesToDynamics => "forces_to_dynamics",
        }
    }

    fn index(self) -> usize {
        self as usize
    }

    /// The producer's period in ticks (the spacing of the stream's samples in simulated time).
    fn producer_every(self, sched: &Schedule) -> u64 {
        match self {
            FaultStream::StateToAero | FaultStream::ForcesToDynamics => sched.aero_every,
            FaultStream::StateToController | FaultStream::FlapsToAero => sched.controller_every,
        }
    }
}

/// One window of faults on a stream: from `start_ns` (inclusive) to `end_ns` (exclusive), by the sample's time.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamWindow {
    pub start_ns: u64,
    /// `u64::MAX`: to the end of the run.
    pub end_ns: u64,
    /// Probability that a sample is lost, [0, 1]; 1 loses every sample of the window (an outage).
    pub drop_probability: f64,
    /// Fixed transport delay, ns.
    pub delay_ns: u64,
    /// Largest random extra delay, ns (uniform in [0, jitter_ns]).
    pub jitter_ns: u64,
}

impl StreamWindow {
    fn contains(&self, t_ns: u64) -> bool {
        t_ns >= self.start_ns && t_ns < self.end_ns
    }
}

/// Sensor noise on the State the controller sees: zero-mean Gaussian, one standard deviation per field group (SI).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NoiseConfig {
    /// phi, theta, psi (rad); the quaternion is re-derived from the noisy angles.
    pub attitude_sigma_rad: f64,
    /// p, q, r (rad/s).
    pub rates_sigma_radps: f64,
    /// airspeed (m/s), clamped at 0.
    pub airspeed_sigma_mps: f64,
    /// alpha, beta (rad).
    pub flow_angle_sigma_rad: f64,
    /// u, v, w inertial velocity in body axes (m/s).
    pub velocity_sigma_mps: f64,
    /// north, east, down (m); the altitude follows the noisy down position.
    pub position_sigma_m: f64,
    pub start_ns: u64,
    pub end_ns: u64,
}

/// A control surface stuck from `start_ns` to `end_ns`, at `deflection_rad` or, if `None`, at the deflection it had
/// at the first aero tick at or after `start_ns`.
#[derive(Debug, Clone, PartialEq)]
pub struct FreezeConfig {
    pub surface: String,
    pub deflection_rad: Option<f64>,
    pub start_ns: u64,
    pub end_ns: u64,
}

/// The scenario's `[faults]` table, validated.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultsConfig {
    /// The scenario file (named in errors).
    pub path: PathBuf,
    pub seed: u64,
    /// Per stream (indexed as [`FaultStream::ALL`]), its windows sorted by start, not overlapping.
    pub streams: [Vec<StreamWindow>; 4],
    pub noise: Option<NoiseConfig>,
    pub freezes: Vec<FreezeConfig>,
}

/// What is wrong with a `[faults]` table.
#[derive(Debug, thiserror::Error)]
pub enum FaultsError {
    #[error("scenario {path}: unknown key `{key}` (known here: {known})")]
    UnknownKey { path: PathBuf, key: String, known: String },
    #[error("scenario {path}: `{field} = {value}`: {problem}")]
    Field { path: PathBuf, field: String, value: String, problem: String },
}

/// Longest delay + jitter of a stream: bounds the queue of samples in flight.
pub const MAX_DELAY_MS: f64 = 10_000.0;

const FAULT_KEYS: &[&str] = &["seed", "stream", "noise", "freeze"];
const WINDOW_KEYS: &[&str] = &["drop_probability", "delay_ms", "jitter_ms", "start_s", "end_s"];
const NOISE_KEYS: &[&str] = &[
    "attitude_sigma_deg",
    "rates_sigma_deg_s",
    "airspeed_sigma_mps",
    "flow_angle_sigma_deg",
    "velocity_sigma_mps",
    "position_sigma_m",
    "start_s",
    "end_s",
];
const FREEZE_KEYS: &[&str] = &["surface", "deflection_deg", "start_s", "end_s"];

struct Ctx<'a> {
    path: &'a Path,
}

impl Ctx<'_> {
    fn bad(&self, field: &str, value: &toml::Value, problem: &str) -> FaultsError {
        FaultsError::Field {
            path: self.path.to_path_buf(),
            field: field.into(),
            value: value.to_string(),
            problem: problem.into(),
        }
    }

    fn check_keys(&self, t: &toml::Table, at: &str, known: &[&str]) -> Result<(), FaultsError> {
        match t.keys().find(|k| !known.contains(&k.as_str())) {
            Some(k) => Err(FaultsError::UnknownKey {
                path: self.path.to_path_buf(),
                key: format!("{at}.{k}"),
                known: known.join(", "),
            }),
            None => Ok(()),
        }
    }

    fn table<'t>(&self, v: &'t toml::Value, field: &str) -> Result<&'t toml::Table, FaultsError> {
        v.as_table().ok_or_else(|| self.bad(field, v, "must be a table"))
    }

    /// A finite number >= 0 (optionally <= max), or the default when absent.
    fn number(&self, t: &toml::Table, at: &str, key: &str, default: f64, max: Option<f64>) -> Result<f64, FaultsError> {
        let Some(v) = t.get(key) else { return Ok(default) };
        let field = format!("{at}.{key}");
        let x = match v {
            toml::Value::Float(f) => *f,
            toml::Value::Integer(i) => *i as f64,
            _ => return Err(self.bad(&field, v, "must be a number")),
        };
        match max {
            Some(m) if !(0.0..=m).contains(&x) => Err(self.bad(&field, v, &format!("must be in [0, {m}]"))),
            None if !(x >= 0.0 && x.is_finite()) => Err(self.bad(&field, v, "must be a finite number >= 0")),
            _ => Ok(x),
        }
    }

    /// `start_s`, `end_s` as ns (end `u64::MAX` when absent); end must be after start.
    fn window(&self, t: &toml::Table, at: &str) -> Result<(u64, u64), FaultsError> {
        let start = secs_to_ns(self.number(t, at, "start_s", 0.0, None)?);
        let end = match t.get("end_s") {
            None => u64::MAX,
            Some(v) => {
                let e = secs_to_ns(self.number(t, at, "end_s", 0.0, None)?);
                if e <= start {
                    return Err(self.bad(&format!("{at}.end_s"), v, "must be after start_s"));
                }
                e
            }
        };
        Ok((start, end))
    }

    /// One `[faults.stream.<name>]` table (or one entry of its array).
    fn stream_window(&self, v: &toml::Value, at: &str) -> Result<StreamWindow, FaultsError> {
        let t = self.table(v, at)?;
        self.check_keys(t, at, WINDOW_KEYS)?;
        let (start_ns, end_ns) = self.window(t, at)?;
        let drop_probability = self.number(t, at, "drop_probability", 0.0, Some(1.0))?;
        let delay_ms = self.number(t, at, "delay_ms", 0.0, Some(MAX_DELAY_MS))?;
        let jitter_ms = self.number(t, at, "jitter_ms", 0.0, Some(MAX_DELAY_MS))?;
        if delay_ms + jitter_ms > MAX_DELAY_MS {
            let v = t.get("jitter_ms").expect("both present when their sum is too large");
            return Err(self.bad(&format!("{at}.jitter_ms"), v, &format!("delay_ms + jitter_ms must be <= {MAX_DELAY_MS}")));
        }
        if drop_probability == 0.0 && delay_ms == 0.0 && jitter_ms == 0.0 {
            return Err(self.bad(at, v, "injects nothing: give drop_probability, delay_ms or jitter_ms"));
        }
        Ok(StreamWindow { start_ns, end_ns, drop_probability, delay_ns: ms_to_ns(delay_ms), jitter_ns: ms_to_ns(jitter_ms) })
    }
}

fn secs_to_ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

fn ms_to_ns(ms: f64) -> u64 {
    (ms * 1e6).round() as u64
}

impl FaultsConfig {
    /// The scenario's `[faults]` (an empty config when there is none).
    pub fn from_scenario(scenario: &Scenario) -> Result<FaultsConfig, FaultsError> {
        FaultsConfig::parse(scenario.section("faults"), &scenario.path)
    }

    /// Parse a `[faults]` table; `path` names the scenario in errors.
    pub fn parse(table: Option<&toml::Table>, path: &Path) -> Result<FaultsConfig, FaultsError> {
        let mut cfg = FaultsConfig { path: path.to_path_buf(), ..FaultsConfig::default() };
        let Some(t) = table else { return Ok(cfg) };
        let cx = Ctx { path };
        cx.check_keys(t, "faults", FAULT_KEYS)?;
        if let Some(v) = t.get("seed") {
            cfg.seed = match v.as_integer() {
                Some(i) if i >= 0 => i as u64,
                _ => return Err(cx.bad("faults.seed", v, "must be an integer >= 0")),
            };
        }
        if let Some(v) = t.get("stream") {
            let streams = cx.table(v, "faults.stream")?;
            let names: Vec<&str> = FaultStream::ALL.iter().map(|s| s.name()).collect();
            cx.check_keys(streams, "faults.stream", &names)?;
            for s in FaultStream::ALL {
                let Some(v) = streams.get(s.name()) else { continue };
                let at = format!("faults.stream.{}", s.name());
                let entries: Vec<(String, &toml::Value)> = match v {
                    toml::Value::Array(a) => a.iter().enumerate().map(|(i, e)| (format!("{at}[{i}]"), e)).collect(),
                    _ => vec![(at.clone(), v)],
                };
                let mut windows = Vec::new();
                for (at, e) in entries {
                    windows.push(cx.stream_window(e, &at)?);
                }
                windows.sort_by_key(|w| w.start_ns);
                if let Some(w) = windows.windows(2).find(|w| w[1].start_ns < w[0].end_ns) {
                    return Err(cx.bad(
                        &format!("{at}.start_s"),
                        &toml::Value::Float(w[1].start_ns as f64 / 1e9),
                        &format!("windows of one stream must not overlap (the one before ends at {} s)", w[0].end_ns as f64 / 1e9),
                    ));
                }
                cfg.streams[s.index()] = windows;
            }
        }
        if let Some(v) = t.get("noise") {
            let n = cx.table(v, "faults.noise")?;
            let at = "faults.noise";
            cx.check_keys(n, at, NOISE_KEYS)?;
            let (start_ns, end_ns) = cx.window(n, at)?;
            let deg = std::f64::consts::PI / 180.0;
            cfg.noise = Some(NoiseConfig {
                attitude_sigma_rad: cx.number(n, at, "attitude_sigma_deg", 0.0, Some(90.0))? * deg,
                rates_sigma_radps: cx.number(n, at, "rates_sigma_deg_s", 0.0, Some(1000.0))? * deg,
                airspeed_sigma_mps: cx.number(n, at, "airspeed_sigma_mps", 0.0, Some(100.0))?,
                flow_angle_sigma_rad: cx.number(n, at, "flow_angle_sigma_deg", 0.0, Some(90.0))? * deg,
                velocity_sigma_mps: cx.number(n, at, "velocity_sigma_mps", 0.0, Some(100.0))?,
                position_sigma_m: cx.number(n, at, "position_sigma_m", 0.0, Some(10_000.0))?,
                start_ns,
                end_ns,
            });
        }
        if let Some(v) = t.get("freeze") {
            let arr = v.as_array().ok_or_else(|| cx.bad("faults.freeze", v, "must be an array of tables ([[faults.freeze]])"))?;
            for (i, e) in arr.iter().enumerate() {
                let at = format!("faults.freeze[{i}]");
                let f = cx.table(e, &at)?;
                cx.check_keys(f, &at, FREEZE_KEYS)?;
                let surface = match f.get("surface") {
                    Some(toml::Value::String(s)) if !s.is_empty() => s.clone(),
                    Some(v) => return Err(cx.bad(&format!("{at}.surface"), v, "must be a control surface's name")),
                    None => {
                        return Err(cx.bad(&format!("{at}.surface"), &toml::Value::String(String::new()), "is missing"));
                    }
                };
                let deflection_rad = match f.get("deflection_deg") {
                    None => None,
                    Some(v) => {
                        let d = match v {
                            toml::Value::Float(x) => *x,
                            toml::Value::Integer(x) => *x as f64,
                            _ => return Err(cx.bad(&format!("{at}.deflection_deg"), v, "must be a number")),
                        };
                        if !(-90.0..=90.0).contains(&d) {
                            return Err(cx.bad(&format!("{at}.deflection_deg"), v, "must be in [-90, 90]"));
                        }
                        Some(d.to_radians())
                    }
                };
                let (start_ns, end_ns) = cx.window(f, &at)?;
                cfg.freezes.push(FreezeConfig { surface, deflection_rad, start_ns, end_ns });
            }
        }
        Ok(cfg)
    }

    /// Check the frozen surfaces against the wing's control surfaces (the plan's order).
    pub fn check_surfaces(&self, surfaces: &[String]) -> Result<(), FaultsError> {
        let path = &self.path;
        for (i, f) in self.freezes.iter().enumerate() {
            if !surfaces.contains(&f.surface) {
                return Err(FaultsError::Field {
                    path: path.to_path_buf(),
                    field: format!("faults.freeze[{i}].surface"),
                    value: format!("{:?}", f.surface),
                    problem: format!("not a control surface of the wing (it has: {})", surfaces.join(", ")),
                });
            }
            if let Some(j) = self.freezes[..i]
                .iter()
                .position(|g| g.surface == f.surface && g.start_ns < f.end_ns && f.start_ns < g.end_ns)
            {
                return Err(FaultsError::Field {
                    path: path.to_path_buf(),
                    field: format!("faults.freeze[{i}].start_s"),
                    value: format!("{}", f.start_ns as f64 / 1e9),
                    problem: format!("overlaps faults.freeze[{j}] of the same surface"),
                });
            }
        }
        Ok(())
    }

    /// True when the table injects anything.
    pub fn is_active(&self) -> bool {
        self.streams.iter().any(|w| !w.is_empty()) || self.noise.is_some() || !self.freezes.is_empty()
    }

    fn stream<M: Copy>(&self, s: FaultStream, sched: &Schedule) -> Option<StreamFault<M>> {
        let w = &self.streams[s.index()];
        (!w.is_empty()).then(|| StreamFault::new(s, w.clone(), self.seed, sched))
    }

    /// The run's fault report for `summary.json` from the wrappers' counters (`None` without faults).
    pub fn report(&self, parts: impl IntoIterator<Item = FaultStats>) -> Option<FaultReport> {
        if !self.is_active() {
            return None;
        }
        let mut r = FaultReport { seed: self.seed, ..Default::default() };
        for p in parts {
            r.streams.extend(p.streams);
            r.noise_samples += p.noise_samples;
            r.frozen.extend(p.frozen);
        }
        let order = |name: &str| FaultStream::ALL.iter().position(|s| s.name() == name);
        r.streams.sort_by_key(|s| order(&s.stream));
        Some(r)
    }
}

// ------------------------------------------------------------------------------------------------ counters

/// What the faults did to one stream.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct StreamFaultStats {
    pub stream: String,
    /// New samples that reached the consumer's wrapper.
    pub received: u64,
    /// Samples lost (drop probability or outage window).
    pub dropped: u64,
    /// Samples given a delay (fixed + jitter) > 0.
    pub delayed: u64,
    /// Consumer ticks that saw an older sample than the newest one received (because of a delay or a drop).
    pub stale_ticks: u64,
}

/// What a frozen surface did.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct FreezeStats {
    pub surface: String,
    /// Aero ticks at which the surface was held.
    pub frozen_ticks: u64,
    /// The deflection it was held at, rad (`None`: its window never started).
    pub deflection_rad: Option<f64>,
}

/// One wrapper's counters (one service's share of the [`FaultReport`]).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct FaultStats {
    pub streams: Vec<StreamFaultStats>,
    /// States given sensor noise.
    pub noise_samples: u64,
    pub frozen: Vec<FreezeStats>,
}

/// Every injected fault of a run: `summary.json`'s `faults`.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct FaultReport {
    pub seed: u64,
    pub streams: Vec<StreamFaultStats>,
    pub noise_samples: u64,
    pub frozen: Vec<FreezeStats>,
}

impl FaultStats {
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        std::fs::write(path, serde_json::to_string_pretty(self).map_err(std::io::Error::other)?)
    }

    pub fn read(path: &Path) -> std::io::Result<FaultStats> {
        serde_json::from_str(&std::fs::read_to_string(path)?).map_err(std::io::Error::other)
    }
}

/// Where a service writes its [`FaultStats`]: beside its `--stats` file, `faults-<role>.json`.
pub fn stats_path(stats_file: &Path, role: Role) -> PathBuf {
    stats_file.with_file_name(format!("faults-{}.json", role.name()))
}

// ------------------------------------------------------------------------------------------------ one stream

/// The faults of one stream, as a queue of samples in flight. `M` is the message type; the queue holds copies,
/// sized once for the longest delay, so offering and delivering never allocate.
struct StreamFault<M> {
    windows: Vec<StreamWindow>,
    rng: SplitMix64,
    /// (deliverable at, key, sample), in order of arrival and of delivery.
    pending: VecDeque<(u64, (u64, u64), M)>,
    capacity: usize,
    delivered: Option<M>,
    /// (seq, step) of the last sample offered and of the one delivered: a repeat is not a new sample.
    last_key: Option<(u64, u64)>,
    delivered_key: Option<(u64, u64)>,
    last_deliver_ns: u64,
    stats: StreamFaultStats,
}

impl<M: Copy> StreamFault<M> {
    fn new(s: FaultStream, windows: Vec<StreamWindow>, seed: u64, sched: &Schedule) -> StreamFault<M> {
        let max_ns = windows.iter().map(|w| w.delay_ns + w.jitter_ns).max().unwrap_or(0);
        let period = (s.producer_every(sched) * sched.dt_ns).max(1);
        let capacity = (max_ns / period) as usize + 2;
        StreamFault {
            windows,
            rng: SplitMix64::for_purpose(seed, s.name()),
            pending: VecDeque::with_capacity(capacity),
            capacity,
            delivered: None,
            last_key: None,
            delivered_key: None,
            last_deliver_ns: 0,
            stats: StreamFaultStats { stream: s.name().into(), ..Default::default() },
        }
    }

    /// A sample the consumer was handed, stamped `t_ns`; `key` tells a new sample from a repeat.
    fn offer(&mut self, m: &M, key: (u64, u64), t_ns: u64) {
        if self.last_key == Some(key) {
            return;
        }
        self.last_key = Some(key);
        self.stats.received += 1;
        if self.delivered.is_none() {
            self.delivered = Some(*m);
            self.delivered_key = Some(key);
            self.last_deliver_ns = t_ns;
            return;
        }
        let Some(w) = self.windows.iter().find(|w| w.contains(t_ns)) else {
            return self.enqueue(m, key, t_ns, 0);
        };
        let p = w.drop_probability;
        if p >= 1.0 || (p > 0.0 && self.rng.uniform() < p) {
            self.stats.dropped += 1;
            return;
        }
        let jitter = if w.jitter_ns > 0 { self.rng.next_u64() % (w.jitter_ns + 1) } else { 0 };
        let delay = w.delay_ns + jitter;
        self.enqueue(m, key, t_ns, delay);
    }

    fn enqueue(&mut self, m: &M, key: (u64, u64), t_ns: u64, delay_ns: u64) {
        if delay_ns > 0 {
            self.stats.delayed += 1;
        }
        // Never before the previous sample: a jittered stream is late, not reordered.
        let at = (t_ns + delay_ns).max(self.last_deliver_ns);
        self.last_deliver_ns = at;
        if self.pending.len() == self.capacity {
            // Only a producer repeating a step (real time) can overflow the queue sized for the delay: the oldest
            // sample in flight is lost.
            self.pending.pop_front();
            self.stats.dropped += 1;
        }
        self.pending.push_back((at, key, *m));
    }

    /// Deliver every sample deliverable at `now_ns` (the newest of them is what the consumer sees).
    fn advance(&mut self, now_ns: u64) {
        while let Some(&(at, key, m)) = self.pending.front() {
            if at > now_ns {
                break;
            }
            self.pending.pop_front();
            self.delivered = Some(m);
            self.delivered_key = Some(key);
        }
    }

    /// One consumer tick at `now_ns`: the sample it sees (counted as stale when it is not the newest received).
    fn deliver(&mut self, now_ns: u64) -> &M {
        self.advance(now_ns);
        self.count_stale();
        self.delivered.as_ref().expect("the first sample is delivered when offered")
    }

    fn count_stale(&mut self) {
        if self.delivered_key != self.last_key {
            self.stats.stale_ticks += 1;
        }
    }
}

fn key<M: Message>(m: &M) -> (u64, u64) {
    (m.header().seq, m.header().step)
}

// ------------------------------------------------------------------------------------------------ sensor noise

/// `ned_from_body` of 3-2-1 Euler angles (phi, theta, psi): `q = q_z(psi) q_y(theta) q_x(phi)`, `[w, x, y, z]`
/// (Stevens & Lewis, Aircraft Control and Simulation, eq. 1.8-18).
pub fn quaternion_from_euler(euler: [f64; 3]) -> [f64; 4] {
    let (sp, cp) = (euler[0] / 2.0).sin_cos();
    let (st, ct) = (euler[1] / 2.0).sin_cos();
    let (ss, cs) = (euler[2] / 2.0).sin_cos();
    [
        cp * ct * cs + sp * st * ss,
        sp * ct * cs - cp * st * ss,
        cp * st * cs + sp * ct * ss,
        cp * ct * ss - sp * st * cs,
    ]
}

struct Noise {
    cfg: NoiseConfig,
    rng: SplitMix64,
    samples: u64,
}

impl Noise {
    /// Add one draw per field of each enabled group, in a fixed order (groups with sigma 0 draw nothing).
    fn apply(&mut self, s: &mut State) {
        let c = &self.cfg;
        let r = &mut self.rng;
        if c.attitude_sigma_rad > 0.0 {
            for e in &mut s.euler {
                *e += c.attitude_sigma_rad * r.normal();
            }
            s.ned_from_body = quaternion_from_euler(s.euler);
        }
        if c.rates_sigma_radps > 0.0 {
            for w in &mut s.omega_body {
                *w += c.rates_sigma_radps * r.normal();
            }
        }
        if c.airspeed_sigma_mps > 0.0 {
            s.airspeed = (s.airspeed + c.airspeed_sigma_mps * r.normal()).max(0.0);
        }
        if c.flow_angle_sigma_rad > 0.0 {
            s.alpha += c.flow_angle_sigma_rad * r.normal();
            s.beta += c.flow_angle_sigma_rad * r.normal();
        }
        if c.velocity_sigma_mps > 0.0 {
            for v in &mut s.vel_body {
                *v += c.velocity_sigma_mps * r.normal();
            }
        }
        if c.position_sigma_m > 0.0 {
            for x in &mut s.pos_ned {
                *x += c.position_sigma_m * r.normal();
            }
            s.altitude = -s.pos_ned[2];
        }
        self.samples += 1;
    }
}

// ------------------------------------------------------------------------------------------------ the wrappers

/// A controller fed through the `state_to_controller` stream faults and the sensor noise. The controller's clock
/// (`time_s`, the pilot table's time) is not delayed; only what it measures is.
pub struct FaultyController<C> {
    inner: C,
    active: bool,
    stream: Option<StreamFault<State>>,
    noise: Option<Noise>,
    noisy: State,
    noise_key: Option<(u64, u64)>,
}

impl<C: ControllerCore> FaultyController<C> {
    pub fn new(inner: C, cfg: &FaultsConfig, sched: &Schedule) -> FaultyController<C> {
        FaultyController {
            inner,
            active: cfg.is_active(),
            stream: cfg.stream(FaultStream::StateToController, sched),
            noise: cfg.noise.clone().map(|c| Noise { cfg: c, rng: SplitMix64::for_purpose(cfg.seed, "noise"), samples: 0 }),
            noisy: State::default(),
            noise_key: None,
        }
    }

    pub fn inner(&self) -> &C {
        &self.inner
    }

    pub fn fault_stats(&self) -> FaultStats {
        FaultStats {
            streams: self.stream.iter().map(|s| s.stats.clone()).collect(),
            noise_samples: self.noise.as_ref().map_or(0, |n| n.samples),
            frozen: Vec::new(),
        }
    }
}

impl<C: ControllerCore> ControllerCore for FaultyController<C> {
    fn step(&mut self, time_s: f64, state: &State, out: &mut FlapCommand) -> Result<(), CoreError> {
        let FaultyController { inner, stream, noise, noisy, noise_key, .. } = self;
        if stream.is_none() && noise.is_none() {
            return inner.step(time_s, state, out);
        }
        let k = key(state);
        let t = state.header.sim_time_ns;
        let mut seen = state;
        if let Some(n) = noise {
            // Noise belongs to the measurement: drawn once per new sample, carried with it through the delays.
            if *noise_key != Some(k) {
                *noise_key = Some(k);
                *noisy = *state;
                if t >= n.cfg.start_ns && t < n.cfg.end_ns {
                    n.apply(noisy);
                }
            }
            seen = noisy;
        }
        if let Some(sf) = stream {
            sf.offer(seen, k, t);
            seen = sf.deliver(t);
        }
        inner.step(time_s, seen, out)
    }
}

/// One frozen surface in the aero wrapper.
struct Freeze {
    index: usize,
    fixed: Option<f64>,
    start_ns: u64,
    end_ns: u64,
    held: Option<f64>,
    stats: FreezeStats,
}

/// The aero model fed through the `state_to_aero` and `flaps_to_aero` stream faults, with frozen surfaces. The
/// consumer's clock is the arriving State's time. The deflections it applies (frozen ones included) are what the
/// `Forces` report, so `trajectory.csv`'s flap columns show the frozen value.
pub struct FaultyAero<A> {
    inner: A,
    active: bool,
    state: Option<StreamFault<State>>,
    flaps: Option<StreamFault<FlapCommand>>,
    freezes: Vec<Freeze>,
    cmd: FlapCommand,
}

impl<A: AeroCore> FaultyAero<A> {
    /// `surfaces`: the wing's control surfaces in flap-index order (the frozen ones are looked up by name).
    pub fn new(inner: A, cfg: &FaultsConfig, surfaces: &[String], sched: &Schedule) -> Result<FaultyAero<A>, FaultsError> {
        cfg.check_surfaces(surfaces)?;
        let freezes = cfg
            .freezes
            .iter()
            .map(|f| Freeze {
                index: surfaces.iter().position(|s| *s == f.surface).expect("checked"),
                fixed: f.deflection_rad,
                start_ns: f.start_ns,
                end_ns: f.end_ns,
                held: None,
                stats: FreezeStats { surface: f.surface.clone(), ..Default::default() },
            })
            .filter(|f| f.index < MAX_SURFACES)
            .collect();
        Ok(FaultyAero {
            inner,
            active: cfg.is_active(),
            state: cfg.stream(FaultStream::StateToAero, sched),
            flaps: cfg.stream(FaultStream::FlapsToAero, sched),
            freezes,
            cmd: FlapCommand::default(),
        })
    }

    pub fn inner(&self) -> &A {
        &self.inner
    }

    pub fn fault_stats(&self) -> FaultStats {
        FaultStats {
            streams: self.state.iter().map(|s| s.stats.clone()).chain(self.flaps.iter().map(|s| s.stats.clone())).collect(),
            noise_samples: 0,
            frozen: self.freezes.iter().map(|f| f.stats.clone()).collect(),
        }
    }
}

impl<A: AeroCore> AeroCore for FaultyAero<A> {
    fn evaluate(&mut self, state: &State, flaps: &FlapCommand, out: &mut Forces) -> Result<(), CoreError> {
        let FaultyAero { inner, state: state_fault, flaps: flaps_fault, freezes, cmd, .. } = self;
        if state_fault.is_none() && flaps_fault.is_none() && freezes.is_empty() {
            return inner.evaluate(state, flaps, out);
        }
        let now = state.header.sim_time_ns;
        let s = match state_fault {
            Some(sf) => {
                sf.offer(state, key(state), now);
                sf.deliver(now)
            }
            None => state,
        };
        *cmd = match flaps_fault {
            Some(ff) => {
                ff.offer(flaps, key(flaps), flaps.header.sim_time_ns);
                *ff.deliver(now)
            }
            None => *flaps,
        };
        for f in freezes.iter_mut() {
            if now >= f.start_ns && now < f.end_ns {
                let v = *f.held.get_or_insert(f.fixed.unwrap_or(cmd.flaps_rad[f.index]));
                cmd.flaps_rad[f.index] = v;
                f.stats.frozen_ticks += 1;
                f.stats.deflection_rad = Some(v);
            }
        }
        inner.evaluate(s, cmd, out)
    }

    fn flap_limits(&self) -> crate::validate::Limits {
        self.inner.flap_limits()
    }
}

/// The dynamics fed through the `forces_to_dynamics` stream faults. Its clock counts the integration ticks
/// (`k * dt_ns`), so a delayed load takes effect at the first dynamics tick at or after `t + delay`, not only at an
/// aero tick. `trajectory.csv` records the loads as aero sent them; the body integrates the delayed ones.
pub struct FaultyDynamics<D> {
    inner: D,
    active: bool,
    forces: Option<StreamFault<Forces>>,
    applied: Option<(u64, u64)>,
    now_ns: u64,
    dt_ns: u64,
}

impl<D: DynamicsCore> FaultyDynamics<D> {
    pub fn new(inner: D, cfg: &FaultsConfig, sched: &Schedule) -> FaultyDynamics<D> {
        FaultyDynamics {
            inner,
            active: cfg.is_active(),
            forces: cfg.stream(FaultStream::ForcesToDynamics, sched),
            applied: None,
            now_ns: 0,
            dt_ns: sched.dt_ns,
        }
    }

    pub fn inner(&self) -> &D {
        &self.inner
    }

    pub fn fault_stats(&self) -> FaultStats {
        FaultStats { streams: self.forces.iter().map(|s| s.stats.clone()).collect(), ..Default::default() }
    }

    /// Hand the inner core the delivered loads if they changed.
    fn push(&mut self) -> Result<(), CoreError> {
        let Some(sf) = &mut self.forces else { return Ok(()) };
        sf.advance(self.now_ns);
        if sf.delivered_key != self.applied {
            self.applied = sf.delivered_key;
            if let Some(f) = &sf.delivered {
                self.inner.apply_forces(f)?;
            }
        }
        Ok(())
    }
}

impl<D: DynamicsCore> DynamicsCore for FaultyDynamics<D> {
    fn fill_state(&mut self, out: &mut State) {
        self.inner.fill_state(out)
    }

    fn fill_state_for_aero(&mut self, out: &mut State) {
        self.inner.fill_state_for_aero(out)
    }

    fn apply_forces(&mut self, forces: &Forces) -> Result<(), CoreError> {
        match &mut self.forces {
            None => self.inner.apply_forces(forces),
            Some(sf) => {
                sf.offer(forces, key(forces), forces.header.sim_time_ns);
                self.push()
            }
        }
    }

    fn integrate(&mut self, dt_s: f64) -> Result<(), CoreError> {
        if self.forces.is_some() {
            self.push()?;
            if let Some(sf) = &mut self.forces {
                sf.count_stale();
            }
        }
        self.inner.integrate(dt_s)?;
        self.now_ns += self.dt_ns;
        Ok(())
    }
}

/// What the three wrappers share: their counters, and writing them beside the service's `--stats` file.
pub trait FaultCounters {
    /// The role whose input the wrapper faults.
    const ROLE: Role;
    fn fault_stats(&self) -> FaultStats;
    /// Whether the scenario injects any fault (in any service).
    fn faults_active(&self) -> bool;

    /// A service's end: with faults configured and a `--stats FILE`, write the counters to [`stats_path`]
    /// (`nuri run` merges them into `summary.json`'s `faults`). A write error is reported, not fatal.
    fn write_stats(&self, stats_file: Option<&Path>) {
        let Some(file) = stats_file else { return };
        if !self.faults_active() {
            return;
        }
        let path = stats_path(file, Self::ROLE);
        if let Err(e) = self.fault_stats().write(&path) {
            eprintln!("{}: cannot write fault counters {}: {e}", Self::ROLE.binary(), path.display());
        }
    }
}

impl<C: ControllerCore> FaultCounters for FaultyController<C> {
    const ROLE: Role = Role::Controller;
    fn fault_stats(&self) -> FaultStats {
        FaultyController::fault_stats(self)
    }
    fn faults_active(&self) -> bool {
        self.active
    }
}

impl<A: AeroCore> FaultCounters for FaultyAero<A> {
    const ROLE: Role = Role::Aero;
    fn fault_stats(&self) -> FaultStats {
        FaultyAero::fault_stats(self)
    }
    fn faults_active(&self) -> bool {
        self.active
    }
}

impl<D: DynamicsCore> FaultCounters for FaultyDynamics<D> {
    const ROLE: Role = Role::Dynamics;
    fn fault_stats(&self) -> FaultStats {
        FaultyDynamics::fault_stats(self)
    }
    fn faults_active(&self) -> bool {
        self.active
    }
}

impl<C: ControllerCore> FaultyController<C> {
    /// `inner` with the faults of `scenario`'s `[faults]` (a service shell's one call).
    pub fn from_scenario(inner: C, scenario: &Scenario) -> Result<FaultyController<C>, FaultsError> {
        Ok(FaultyController::new(inner, &FaultsConfig::from_scenario(scenario)?, &scenario.schedule()))
    }
}

impl<A: AeroCore> FaultyAero<A> {
    /// `inner` with the faults of `scenario`'s `[faults]`; `surfaces` in the wing's order.
    pub fn from_scenario(inner: A, scenario: &Scenario, surfaces: &[String]) -> Result<FaultyAero<A>, FaultsError> {
        FaultyAero::new(inner, &FaultsConfig::from_scenario(scenario)?, surfaces, &scenario.schedule())
    }
}

impl<D: DynamicsCore> FaultyDynamics<D> {
    /// `inner` with the faults of `scenario`'s `[faults]`.
    pub fn from_scenario(inner: D, scenario: &Scenario) -> Result<FaultyDynamics<D>, FaultsError> {
        Ok(FaultyDynamics::new(inner, &FaultsConfig::from_scenario(scenario)?, &scenario.schedule()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Rates;

    const DEG: f64 = std::f64::consts::PI / 180.0;

    fn sched(duration_s: f64) -> Schedule {
        Schedule::new(&Rates { dynamics_hz: 1000, aero_hz: 250, controller_hz: 100, output_hz: 100 }, duration_s).unwrap()
    }

    fn cfg(text: &str) -> FaultsConfig {
        let t: toml::Table = text.parse().unwrap();
        FaultsConfig::parse(t.get("faults").and_then(|v| v.as_table()), Path::new("s.toml")).unwrap()
    }

    fn cfg_err(text: &str) -> String {
        let t: toml::Table = text.parse().unwrap();
        FaultsConfig::parse(t.get("faults").and_then(|v| v.as_table()), Path::new("s.toml")).unwrap_err().to_string()
    }

    /// The State of tick `k` as the bus delivers it (seq counting from 1), with a recognisable payload.
    fn state_at(sched: &Schedule, k: u64) -> State {
        let mut s = State::default();
        s.header.seq = k + 1;
        s.header.step = k;
        s.header.sim_time_ns = sched.sim_time_ns(k);
        s.euler = [0.1, 0.05, 1.0];
        s.ned_from_body = quaternion_from_euler(s.euler);
        s.omega_body = [0.01, -0.02, 0.03];
        s.airspeed = 7.0;
        s.alpha = 0.08;
        s.beta = 0.0;
        s.vel_body = [7.0, 0.0, 0.5];
        s.pos_ned = [10.0, -3.0, -100.0];
        s.altitude = 100.0;
        s
    }

    /// Remembers every State it was given.
    #[derive(Default)]
    struct ToyController {
        seen: Vec<State>,
    }

    impl ControllerCore for ToyController {
        fn step(&mut self, time_s: f64, state: &State, out: &mut FlapCommand) -> Result<(), CoreError> {
            self.seen.push(*state);
            out.flap_count = 2;
            out.flaps_rad = [0.0; 8];
            out.flaps_rad[0] = 0.1 * time_s;
            out.flaps_rad[1] = -0.1 * time_s;
            Ok(())
        }
    }

    /// Runs `c` on every controller tick of `sched`; returns (now, seen step) per tick.
    fn fly_controller(c: &mut FaultyController<ToyController>, sched: &Schedule) -> Vec<(u64, u64)> {
        let mut out = FlapCommand::default();
        let mut k = 0;
        let mut r = Vec::new();
        while k <= sched.total_ticks {
            c.step(sched.time_s(k), &state_at(sched, k), &mut out).unwrap();
            r.push((sched.sim_time_ns(k), c.inner().seen.last().unwrap().header.step));
            k += sched.controller_every;
        }
        r
    }

    #[test]
    fn splitmix64_matches_the_published_sequence() {
        // Rosetta Code, "Pseudo-random numbers/Splitmix64": seed 1234567.
        let mut r = SplitMix64::new(1234567);
        let want = [6457827717110365317, 3203168211198807973, 9817491932198370423, 4593380528125082431, 16408922859458223821];
        for w in want {
            assert_eq!(r.next_u64(), w);
        }
    }

    #[test]
    fn quaternion_from_euler_is_the_3_2_1_product() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let close = |a: [f64; 4], b: [f64; 4]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-15);
        assert!(close(quaternion_from_euler([0.0, 0.0, 90.0 * DEG]), [h, 0.0, 0.0, h]));
        assert!(close(quaternion_from_euler([0.0, 90.0 * DEG, 0.0]), [h, 0.0, h, 0.0]));
        assert!(close(quaternion_from_euler([90.0 * DEG, 0.0, 0.0]), [h, h, 0.0, 0.0]));
        // General angles: the Hamilton product q_z(psi) q_y(theta) q_x(phi).
        let mul = |a: [f64; 4], b: [f64; 4]| {
            [
                a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
                a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
                a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
                a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
            ]
        };
        let (phi, theta, psi) = (0.3, -0.7, 2.1);
        let qx = [(phi / 2.0f64).cos(), (phi / 2.0f64).sin(), 0.0, 0.0];
        let qy = [(theta / 2.0f64).cos(), 0.0, (theta / 2.0f64).sin(), 0.0];
        let qz = [(psi / 2.0f64).cos(), 0.0, 0.0, (psi / 2.0f64).sin()];
        assert!(close(quaternion_from_euler([phi, theta, psi]), mul(qz, mul(qy, qx))));
    }

    /// A fixed 25 ms delay on the 100 Hz state stream: at every tick the controller sees the newest sample with
    /// t + 25 ms <= now, i.e. the sample of floor((now - 25 ms) / 10 ms) * 10 ms (the first sample until then).
    #[test]
    fn delay_delivers_the_newest_sample_old_enough() {
        let sc = sched(2.0);
        let c = cfg("[faults.stream.state_to_controller]\ndelay_ms = 25\n");
        let mut w = FaultyController::new(ToyController::default(), &c, &sc);
        let r = fly_controller(&mut w, &sc);
        assert_eq!(r.len(), 201);
        for &(now, step) in &r {
            let want_ns = (now.saturating_sub(25_000_000) / 10_000_000) * 10_000_000;
            assert_eq!(sc.sim_time_ns(step), want_ns, "at {now} ns");
        }
        // 40 ms after 25 ms of delay: the sample of 10 ms.
        assert_eq!(r[4], (40_000_000, 10));
        let s = &w.fault_stats().streams[0];
        assert_eq!((s.received, s.delayed, s.dropped), (201, 200, 0));
        assert_eq!(s.stale_ticks, 200, "every tick but the first sees an older sample than the newest");
    }

    /// A 3 ms delay on the 250 Hz forces: the body integrates with the loads of aero tick j from dynamics tick
    /// j + 3 on (the dynamics' 1 ms resolution, not the aero's 4 ms).
    #[test]
    fn delayed_forces_take_effect_at_the_dynamics_tick() {
        #[derive(Default)]
        struct ToyDynamics {
            applied: u64,
            per_tick: Vec<u64>,
        }
        impl DynamicsCore for ToyDynamics {
            fn fill_state(&mut self, _: &mut State) {}
            fn apply_forces(&mut self, f: &Forces) -> Result<(), CoreError> {
                self.applied = f.header.step;
                Ok(())
            }
            fn integrate(&mut self, _: f64) -> Result<(), CoreError> {
                self.per_tick.push(self.applied);
                Ok(())
            }
        }
        let sc = sched(1.0);
        let c = cfg("[faults.stream.forces_to_dynamics]\ndelay_ms = 3\n");
        let mut d = FaultyDynamics::new(ToyDynamics::default(), &c, &sc);
        for k in 0..sc.total_ticks {
            if k % sc.aero_every == 0 {
                let mut f = Forces::default();
                f.header.seq = k / 4 + 1;
                f.header.step = k;
                f.header.sim_time_ns = sc.sim_time_ns(k);
                d.apply_forces(&f).unwrap();
            }
            d.integrate(sc.dt_s).unwrap();
        }
        for (k, &applied) in d.inner().per_tick.iter().enumerate() {
            let want = if k < 3 { 0 } else { (k as u64 - 3) / 4 * 4 };
            assert_eq!(applied, want, "tick {k}");
        }
        let s = &d.fault_stats().streams[0];
        assert_eq!((s.received, s.delayed), (250, 249));
        // Stale: the 3 ticks after each aero tick (the first one excepted).
        assert_eq!(s.stale_ticks, 249 * 3);
    }

    /// Jitter up to 35 ms on top of 5 ms: samples arrive late by varying amounts but never out of order, and
    /// never later than the bound.
    #[test]
    fn jitter_varies_the_delay_without_reordering() {
        let sc = sched(20.0);
        let c = cfg("[faults]\nseed = 3\n[faults.stream.state_to_controller]\ndelay_ms = 5\njitter_ms = 35\n");
        let mut w = FaultyController::new(ToyController::default(), &c, &sc);
        let r = fly_controller(&mut w, &sc);
        let mut lags = std::collections::BTreeSet::new();
        for pair in r.windows(2) {
            assert!(pair[1].1 >= pair[0].1, "out of order: {pair:?}");
        }
        for &(now, step) in &r {
            let seen = sc.sim_time_ns(step);
            assert!(seen <= now);
            // Every sample is deliverable by t + 40 ms: the seen one is at most 40 ms + one period old.
            let oldest = (now.saturating_sub(40_000_000) / 10_000_000) * 10_000_000;
            assert!(seen >= oldest, "now {now}: saw {seen}");
            lags.insert(now - seen);
        }
        // Lags of 10, 20, 30, 40 ms (and 0 at the start) all occur.
        for l in [10_000_000, 20_000_000, 30_000_000, 40_000_000] {
            assert!(lags.contains(&l), "{lags:?}");
        }
    }

    /// Drop probability 0.3 over 20 000 samples: the count within 4 binomial sigmas; an outage window loses every
    /// sample in it and the consumer keeps the last one before it.
    #[test]
    fn drops_follow_the_probability_and_the_window() {
        let sc = sched(200.0);
        let c = cfg("[faults]\nseed = 11\n[faults.stream.state_to_controller]\ndrop_probability = 0.3\n");
        let mut w = FaultyController::new(ToyController::default(), &c, &sc);
        fly_controller(&mut w, &sc);
        let s = &w.fault_stats().streams[0];
        let n = (s.received - 1) as f64; // the first sample is never dropped
        let (mean, sd) = (0.3 * n, (n * 0.3 * 0.7).sqrt());
        assert!(((s.dropped as f64) - mean).abs() < 4.0 * sd, "{} dropped of {n}, expected {mean} +- {sd}", s.dropped);
        assert_eq!(s.received, 20_001);

        let sc = sched(3.0);
        let c = cfg("[[faults.stream.state_to_controller]]\ndrop_probability = 1\nstart_s = 1.0\nend_s = 1.5\n");
        let mut w = FaultyController::new(ToyController::default(), &c, &sc);
        for (now, step) in fly_controller(&mut w, &sc) {
            let want = if (1_000_000_000..1_500_000_000).contains(&now) { 990 } else { now / 1_000_000 };
            assert_eq!(step, want, "at {now} ns");
        }
        let s = &w.fault_stats().streams[0];
        assert_eq!((s.dropped, s.stale_ticks), (50, 50));
    }

    /// Noise: per field group, mean and standard deviation of (seen - true) within statistical bounds over 20 000
    /// samples (4 sigma of the mean, sigma / sqrt(N), and of the standard deviation, sigma / sqrt(2 N)); the groups
    /// without sigma are untouched; the quaternion follows the noisy Euler angles.
    #[test]
    fn noise_has_the_stated_statistics() {
        let sc = sched(200.0);
        let c = cfg(
            "[faults]\nseed = 5\n[faults.noise]\nattitude_sigma_deg = 0.5\nrates_sigma_deg_s = 2\nairspeed_sigma_mps = 0.3\nposition_sigma_m = 1.5\n",
        );
        let mut w = FaultyController::new(ToyController::default(), &c, &sc);
        fly_controller(&mut w, &sc);
        let truth = state_at(&sc, 0);
        let seen = &w.inner().seen;
        let n = seen.len() as f64;
        let check = |name: &str, sigma: f64, f: &dyn Fn(&State) -> f64| {
            let d: Vec<f64> = seen.iter().map(|s| f(s) - f(&truth)).collect();
            let mean = d.iter().sum::<f64>() / n;
            let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            assert!(mean.abs() < 4.0 * sigma / n.sqrt(), "{name}: mean {mean}, sigma {sigma}");
            assert!((sd - sigma).abs() < 4.0 * sigma / (2.0 * n).sqrt(), "{name}: sd {sd}, sigma {sigma}");
        };
        check("theta", 0.5 * DEG, &|s| s.euler[1]);
        check("psi", 0.5 * DEG, &|s| s.euler[2]);
        check("q", 2.0 * DEG, &|s| s.omega_body[1]);
        check("airspeed", 0.3, &|s| s.airspeed);
        check("pos_e", 1.5, &|s| s.pos_ned[1]);
        check("altitude", 1.5, &|s| s.altitude);
        // p and q noise are independent: correlation within 4 / sqrt(N).
        let (p0, q0) = (truth.omega_body[0], truth.omega_body[1]);
        let r = seen.iter().map(|s| (s.omega_body[0] - p0) * (s.omega_body[1] - q0)).sum::<f64>() / n / (2.0 * DEG).powi(2);
        assert!(r.abs() < 4.0 / n.sqrt(), "corr {r}");
        for s in seen {
            assert_eq!((s.alpha, s.beta, s.vel_body), (truth.alpha, truth.beta, truth.vel_body));
            assert_eq!(s.ned_from_body, quaternion_from_euler(s.euler));
        }
        assert_eq!(w.fault_stats().noise_samples, 20_001);
    }

    /// Same seed, same noisy, jittered, lossy sequence, bit for bit; another seed, another one.
    #[test]
    fn the_seed_decides_the_sequence() {
        let sc = sched(5.0);
        let text = |seed: u64| {
            format!(
                "[faults]\nseed = {seed}\n[faults.noise]\nattitude_sigma_deg = 1\nflow_angle_sigma_deg = 0.5\n\
                 [faults.stream.state_to_controller]\ndrop_probability = 0.2\njitter_ms = 30\n"
            )
        };
        let run = |seed: u64| {
            let mut w = FaultyController::new(ToyController::default(), &cfg(&text(seed)), &sc);
            fly_controller(&mut w, &sc);
            let bits: Vec<[u64; 5]> = w
                .inner()
                .seen
                .iter()
                .map(|s| [s.header.step, s.euler[0].to_bits(), s.euler[1].to_bits(), s.alpha.to_bits(), s.beta.to_bits()])
                .collect();
            (bits, w.fault_stats())
        };
        let (a, sa) = run(42);
        let (b, sb) = run(42);
        let (c, sc2) = run(43);
        assert_eq!(a, b);
        assert_eq!(sa, sb);
        assert_ne!(a, c);
        assert_ne!(sa.streams[0].dropped, 0);
        assert!(sa.streams[0].dropped != sc2.streams[0].dropped || a != c);
    }

    /// Remembers the deflections it was asked to fly with.
    #[derive(Default)]
    struct ToyAero {
        flaps: Vec<[f64; 2]>,
    }

    impl AeroCore for ToyAero {
        fn evaluate(&mut self, _: &State, flaps: &FlapCommand, out: &mut Forces) -> Result<(), CoreError> {
            self.flaps.push([flaps.flaps_rad[0], flaps.flaps_rad[1]]);
            out.flaps_rad = flaps.flaps_rad;
            out.flap_count = flaps.flap_count;
            Ok(())
        }
    }

    /// Right elevon stuck at its value at 0.5 s from then on; left elevon stuck at 3 deg from 0.2 to 0.4 s only.
    /// The command keeps moving (0.1 rad/s ramp); the frozen ticks are the aero ticks in the windows.
    #[test]
    fn frozen_surfaces_hold_while_the_command_moves() {
        let sc = sched(1.0);
        let c = cfg(
            "[[faults.freeze]]\nsurface = \"elevon_right\"\nstart_s = 0.5\n\
             [[faults.freeze]]\nsurface = \"elevon_left\"\ndeflection_deg = 3\nstart_s = 0.2\nend_s = 0.4\n",
        );
        let surfaces = vec!["elevon_left".to_string(), "elevon_right".to_string()];
        let mut a = FaultyAero::new(ToyAero::default(), &c, &surfaces, &sc).unwrap();
        let mut flaps = FlapCommand::default();
        let mut forces = Forces::default();
        let mut times = Vec::new();
        for k in 0..=sc.total_ticks {
            if k % sc.controller_every == 0 {
                let t = sc.time_s(k);
                flaps.header.step = k;
                flaps.header.seq = k / 10 + 1;
                flaps.header.sim_time_ns = sc.sim_time_ns(k);
                flaps.flap_count = 2;
                flaps.flaps_rad[0] = 0.1 * t;
                flaps.flaps_rad[1] = -0.1 * t;
            }
            if k % sc.aero_every == 0 {
                a.evaluate(&state_at(&sc, k), &flaps, &mut forces).unwrap();
                times.push((sc.sim_time_ns(k), flaps.flaps_rad));
                assert_eq!(forces.flaps_rad[..2], a.inner().flaps.last().unwrap()[..], "Forces report the applied flaps");
            }
        }
        for (&(t, cmd), applied) in times.iter().zip(&a.inner().flaps) {
            let left = if (200_000_000..400_000_000).contains(&t) { 3.0 * DEG } else { cmd[0] };
            // The command of the last controller tick <= 0.5 s: -0.1 * 0.5.
            let right = if t >= 500_000_000 { -0.05 } else { cmd[1] };
            assert_eq!(applied[0], left, "t {t}");
            assert_eq!(applied[1], right, "t {t}");
        }
        assert_ne!(times.last().unwrap().1[1], -0.05, "the command moved on");
        let st = a.fault_stats();
        assert_eq!(st.frozen[0], FreezeStats { surface: "elevon_right".into(), frozen_ticks: 126, deflection_rad: Some(-0.05) });
        assert_eq!(st.frozen[1].frozen_ticks, 50);
        assert_eq!(st.frozen[1].deflection_rad, Some(3.0 * DEG));
    }

    /// No `[faults]`: the wrappers hand the very same input through.
    #[test]
    fn without_faults_the_wrappers_are_transparent() {
        let c = FaultsConfig::parse(None, Path::new("s.toml")).unwrap();
        assert!(!c.is_active());
        assert_eq!(c.report(Vec::new()), None);
        let sc = sched(1.0);
        let mut w = FaultyController::new(ToyController::default(), &c, &sc);
        let r = fly_controller(&mut w, &sc);
        assert!(r.iter().all(|&(now, step)| sc.sim_time_ns(step) == now));
        for (k, s) in w.inner().seen.iter().enumerate() {
            let want = state_at(&sc, k as u64 * 10);
            assert_eq!(format!("{s:?}"), format!("{want:?}"));
        }
        assert_eq!(w.fault_stats(), FaultStats::default());
    }

    /// A toy closed loop for `run_in_process`: a damped pitch axis driven by the flaps, a P controller.
    struct LoopDynamics {
        theta: f64,
        q: f64,
        moment: f64,
    }
    impl DynamicsCore for LoopDynamics {
        fn fill_state(&mut self, out: &mut State) {
            out.euler = [0.0, self.theta, 0.0];
            out.ned_from_body = quaternion_from_euler(out.euler);
            out.omega_body = [0.0, self.q, 0.0];
            out.airspeed = 7.0;
        }
        fn apply_forces(&mut self, f: &Forces) -> Result<(), CoreError> {
            self.moment = f.moment_body[1];
            Ok(())
        }
        fn integrate(&mut self, dt: f64) -> Result<(), CoreError> {
            self.q += (self.moment - 0.5 * self.q) * dt;
            self.theta += self.q * dt;
            Ok(())
        }
    }
    struct LoopAero;
    impl AeroCore for LoopAero {
        fn evaluate(&mut self, s: &State, flaps: &FlapCommand, out: &mut Forces) -> Result<(), CoreError> {
            out.moment_body = [0.0, 2.0 * s.euler[1] - 5.0 * (flaps.flaps_rad[0] + flaps.flaps_rad[1]), 0.0];
            out.flap_count = 2;
            out.flaps_rad = flaps.flaps_rad;
            Ok(())
        }
    }
    struct LoopController;
    impl ControllerCore for LoopController {
        fn step(&mut self, t: f64, s: &State, out: &mut FlapCommand) -> Result<(), CoreError> {
            let u = 0.8 * (s.euler[1] - 0.1 * (t * 3.0).sin()) + 0.2 * s.omega_body[1];
            out.flap_count = 2;
            out.flaps_rad[0] = u;
            out.flaps_rad[1] = u;
            Ok(())
        }
    }

    /// `run_in_process` of the toy loop, optionally through the wrappers of `faults`: the trajectory bytes.
    fn toy_flight(faults: Option<&str>) -> Vec<u8> {
        let sc = sched(3.0);
        let surfaces = vec!["elevon_left".to_string(), "elevon_right".to_string()];
        let mut rec = crate::recorder::TrajectoryRecorder::new(Vec::new(), &surfaces).unwrap();
        let d = LoopDynamics { theta: 0.05, q: 0.0, moment: 0.0 };
        let result = match faults {
            None => crate::lockstep::run_in_process(&sc, &mut { d }, &mut LoopAero, &mut LoopController, &mut rec, &mut |_| {}).1,
            Some(text) => {
                let c = if text.is_empty() { FaultsConfig::parse(None, Path::new("s.toml")).unwrap() } else { cfg(text) };
                let mut d = FaultyDynamics::new(d, &c, &sc);
                let mut a = FaultyAero::new(LoopAero, &c, &surfaces, &sc).unwrap();
                let mut k = FaultyController::new(LoopController, &c, &sc);
                crate::lockstep::run_in_process(&sc, &mut d, &mut a, &mut k, &mut rec, &mut |_| {}).1
            }
        };
        result.unwrap();
        rec.into_inner().unwrap()
    }

    /// In the real loop: wrappers without faults write the same bytes as the bare cores; with faults the flight
    /// differs and is the same twice.
    #[test]
    fn in_process_wrappers_are_transparent_and_faults_repeatable() {
        let bare = toy_flight(None);
        assert_eq!(bare, toy_flight(Some("")));
        let faults = "[faults]\nseed = 4\n[faults.noise]\nattitude_sigma_deg = 0.5\n\
                      [faults.stream.forces_to_dynamics]\ndelay_ms = 6\njitter_ms = 3\n\
                      [[faults.freeze]]\nsurface = \"elevon_left\"\nstart_s = 1\n";
        let faulty = toy_flight(Some(faults));
        assert_ne!(bare, faulty);
        assert_eq!(faulty, toy_flight(Some(faults)));
    }

    #[test]
    fn parsing_reads_every_key_in_si() {
        let c = cfg(
            "[faults]\nseed = 9\n[faults.noise]\nrates_sigma_deg_s = 1\nflow_angle_sigma_deg = 2\nvelocity_sigma_mps = 0.1\nend_s = 4\n\
             [[faults.stream.flaps_to_aero]]\ndelay_ms = 20\njitter_ms = 4.5\nend_s = 1\n\
             [[faults.stream.flaps_to_aero]]\ndrop_probability = 1\nstart_s = 2\nend_s = 2.5\n\
             [faults.stream.state_to_aero]\ndrop_probability = 0.25\n",
        );
        assert_eq!(c.seed, 9);
        let f = &c.streams[FaultStream::FlapsToAero.index()];
        assert_eq!(f[0], StreamWindow { start_ns: 0, end_ns: 1_000_000_000, drop_probability: 0.0, delay_ns: 20_000_000, jitter_ns: 4_500_000 });
        assert_eq!(f[1], StreamWindow { start_ns: 2_000_000_000, end_ns: 2_500_000_000, drop_probability: 1.0, delay_ns: 0, jitter_ns: 0 });
        assert_eq!(c.streams[FaultStream::StateToAero.index()][0].end_ns, u64::MAX);
        let n = c.noise.as_ref().unwrap();
        assert_eq!((n.rates_sigma_radps, n.flow_angle_sigma_rad, n.velocity_sigma_mps), (DEG, 2.0 * DEG, 0.1));
        assert_eq!((n.attitude_sigma_rad, n.end_ns), (0.0, 4_000_000_000));
        assert!(c.is_active());
    }

    #[test]
    fn bad_values_are_errors_naming_the_field() {
        let e = cfg_err("[faults.stream.state_to_controller]\ndrop_probability = 1.5\n");
        assert!(e.contains("`faults.stream.state_to_controller.drop_probability = 1.5`: must be in [0, 1]"), "{e}");
        assert!(e.contains("s.toml"), "{e}");
        let e = cfg_err("[faults.stream.state_to_controller]\ndelay = 5\n");
        assert!(e.contains("unknown key `faults.stream.state_to_controller.delay`"), "{e}");
        let e = cfg_err("[faults.stream.controller]\ndelay_ms = 5\n");
        assert!(e.contains("unknown key `faults.stream.controller`") && e.contains("state_to_controller"), "{e}");
        let e = cfg_err("[faults]\nsed = 1\n");
        assert!(e.contains("`faults.sed`"), "{e}");
        let e = cfg_err("[faults]\nseed = -1\n");
        assert!(e.contains("`faults.seed = -1`: must be an integer >= 0"), "{e}");
        let e = cfg_err("[faults.stream.forces_to_dynamics]\ndelay_ms = -2\n");
        assert!(e.contains("`faults.stream.forces_to_dynamics.delay_ms = -2`"), "{e}");
        let e = cfg_err("[faults.stream.forces_to_dynamics]\ndelay_ms = 9000\njitter_ms = 2000\n");
        assert!(e.contains("jitter_ms") && e.contains("<= 10000"), "{e}");
        let e = cfg_err("[faults.stream.state_to_aero]\nstart_s = 1\n");
        assert!(e.contains("injects nothing"), "{e}");
        let e = cfg_err("[faults.stream.state_to_aero]\ndelay_ms = 1\nstart_s = 2\nend_s = 1\n");
        assert!(e.contains("`faults.stream.state_to_aero.end_s = 1`: must be after start_s"), "{e}");
        let e = cfg_err(
            "[[faults.stream.state_to_aero]]\ndelay_ms = 1\nend_s = 2\n[[faults.stream.state_to_aero]]\ndelay_ms = 2\nstart_s = 1\n",
        );
        assert!(e.contains("must not overlap"), "{e}");
        let e = cfg_err("[faults.noise]\nattitude_sigma_deg = \"big\"\n");
        assert!(e.contains("`faults.noise.attitude_sigma_deg = \"big\"`: must be a number"), "{e}");
        let e = cfg_err("[faults.noise]\nrates_sigma_rad = 1\n");
        assert!(e.contains("`faults.noise.rates_sigma_rad`"), "{e}");
        let e = cfg_err("[faults.freeze]\nsurface = \"x\"\n");
        assert!(e.contains("must be an array of tables"), "{e}");
        let e = cfg_err("[[faults.freeze]]\ndeflection_deg = 3\n");
        assert!(e.contains("`faults.freeze[0].surface") && e.contains("is missing"), "{e}");
        let e = cfg_err("[[faults.freeze]]\nsurface = \"a\"\ndeflection_deg = 95\n");
        assert!(e.contains("`faults.freeze[0].deflection_deg = 95`: must be in [-90, 90]"), "{e}");
        let surfaces = vec!["elevon_left".to_string(), "elevon_right".to_string()];
        let c = cfg("[[faults.freeze]]\nsurface = \"aileron\"\n");
        let e = c.check_surfaces(&surfaces).unwrap_err().to_string();
        assert!(e.contains("`faults.freeze[0].surface = \"aileron\"`: not a control surface") && e.contains("elevon_left"), "{e}");
        let c = cfg("[[faults.freeze]]\nsurface = \"elevon_left\"\n[[faults.freeze]]\nsurface = \"elevon_left\"\nstart_s = 3\n");
        let e = c.check_surfaces(&surfaces).unwrap_err().to_string();
        assert!(e.contains("faults.freeze[1]") && e.contains("overlaps faults.freeze[0]"), "{e}");
    }
}

#[cfg(test)]
mod doc_tests {
    use super::*;

    /// The example of docs/config-scenario.md parses, with the values it states.
    #[test]
    fn the_documented_example_is_valid() {
        let doc = include_str!("../../docs/config-scenario.md");
        let section = &doc[doc.find("## Fault injection").expect("section")..];
        let start = section.find("```toml\n").expect("example") + 8;
        let text = &section[start..start + section[start..].find("```").expect("end")];
        let table: toml::Table = text.parse().expect("TOML");
        let c = FaultsConfig::parse(table.get("faults").and_then(|v| v.as_table()), Path::new("doc")).unwrap();
        assert_eq!(c.seed, 17);
        let flaps = &c.streams[FaultStream::FlapsToAero.index()];
        assert_eq!(flaps.len(), 2);
        assert_eq!((flaps[1].start_ns, flaps[1].end_ns, flaps[1].drop_probability), (5_000_000_000, 5_500_000_000, 1.0));
        assert_eq!(c.streams[FaultStream::StateToController.index()][0].delay_ns, 20_000_000);
        assert_eq!(c.freezes[0].surface, "elevon_right");
        assert!((c.noise.as_ref().unwrap().attitude_sigma_rad - 0.3f64.to_radians()).abs() < 1e-15);
        c.check_surfaces(&["elevon_left".into(), "elevon_right".into()]).unwrap();
    }
}
