//! The lockstep loops: one per role for the three-process run, and [`run_in_process`] that calls the three cores
//! directly. All four follow [`Schedule::plan`] (see `schedule.rs` for the order of a tick), and the cores see
//! only message structs, so the in-process run and the three-process run feed bit-identical inputs to the same
//! library calls and write the same `trajectory.csv`.

use std::io::Write;
use std::time::{Duration, Instant};

use crate::bus::{Bus, Inbox, OnInvalid, Outbox, Sleeper, Stream, Waker};
use crate::messages::{FLAG_STOP, FlapCommand, Forces, Message, Role, State, Status, phase};
use crate::recorder::TrajectoryRecorder;
use crate::schedule::Schedule;
use crate::signals;
use crate::stats::ServiceStats;
use crate::wait::{WaitError, WaitPolicy, stop_reason, wait_for_peers, wait_step};
use crate::liveness::{finish_stats, status_msg, stop_flags};

/// An error from a library, boxed (the libraries have their own thiserror enums).
pub type CoreError = Box<dyn std::error::Error + Send + Sync>;

/// The dynamics library seen from the schedule.
pub trait DynamicsCore {
    /// Write the current flight state into `out`'s payload (not its header).
    fn fill_state(&mut self, out: &mut State);
    /// Write at least what an aero core reads (`velocity_air_body`, `omega_body`, `density`) with the bits
    /// `fill_state` would give them; other fields may keep what the last fill left. The in-process runner calls
    /// it on ticks where only aero reads the state (12 000 of the 18 000 fills of the default flight), so the
    /// Euler angles and flight path are not computed for nobody. A wrapper core should forward it. Default:
    /// `fill_state`.
    fn fill_state_for_aero(&mut self, out: &mut State) {
        self.fill_state(out)
    }
    /// Take the loads of an aero tick; they are held until the next one (zero-order hold).
    fn apply_forces(&mut self, forces: &Forces) -> Result<(), CoreError>;
    /// Advance one tick.
    fn integrate(&mut self, dt_s: f64) -> Result<(), CoreError>;
}

/// The aero library seen from the schedule.
pub trait AeroCore {
    /// Loads for `state` with the deflections of `flaps`; fill `out`'s payload, including the flaps applied.
    fn evaluate(&mut self, state: &State, flaps: &FlapCommand, out: &mut Forces) -> Result<(), CoreError>;
    /// What a valid `FlapCommand` looks like for this wing (surface count, deflection bound).
    fn flap_limits(&self) -> crate::validate::Limits {
        crate::validate::Limits::default()
    }
}

/// The controller library seen from the schedule.
pub trait ControllerCore {
    /// One controller step at simulated time `time_s`; fill `out`'s payload.
    fn step(&mut self, time_s: f64, state: &State, out: &mut FlapCommand) -> Result<(), CoreError>;
}

/// Why a loop ended early.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error(transparent)]
    Wait(#[from] WaitError),
    #[error("{role} library failed at t = {time_s} s: {message}")]
    Core { role: Role, time_s: f64, message: String },
    #[error("writing the trajectory: {0}")]
    Io(#[from] std::io::Error),
    #[error(transparent)]
    Bus(#[from] crate::bus::BusError),
}

impl LoopError {
    /// True for an orderly stop (signal, or a peer that stopped or left), false for a failure.
    pub fn is_stop(&self) -> bool {
        matches!(self, LoopError::Wait(WaitError::Stopped(_) | WaitError::PeerStopped { error: false, .. }))
    }

    pub fn end_reason(&self) -> String {
        match self {
            LoopError::Wait(w) => w.end_reason(),
            e => format!("error: {e}"),
        }
    }
}

fn core_err(role: Role, time_s: f64) -> impl FnOnce(CoreError) -> LoopError {
    move |e| LoopError::Core { role, time_s, message: e.to_string() }
}

/// Status messages per simulated second.
const STATUS_HZ: u64 = 10;

/// Time spent in one of two buckets, with the clock read once per switch.
struct Clock {
    compute: Duration,
    wait: Duration,
}

impl Clock {
    fn new() -> Self {
        Clock { compute: Duration::ZERO, wait: Duration::ZERO }
    }
}


/// After its last tick a consumer waits until the dynamics says it stops (or leaves), so that nothing it sent
/// is still unread when it exits.
fn wait_for_stop<M: Message>(inbox: &mut Inbox<M>, sleeper: &mut Sleeper, timeout: Duration) {
    let t0 = Instant::now();
    while t0.elapsed() < timeout && !signals::stop_requested() {
        if inbox.poll().is_err() || inbox.producer_stopped() || inbox.live_publishers() == 0 {
            return;
        }
        sleeper.announce(u64::MAX);
        let _ = inbox.poll();
        if inbox.producer_stopped() {
            sleeper.awake();
            return;
        }
        let _ = sleeper.sleep(Duration::from_millis(5));
        sleeper.awake();
    }
}

// ------------------------------------------------------------------------------------------------ dynamics

/// The dynamics service's ports.
pub struct DynamicsPorts {
    pub state_aero: Outbox<State>,
    pub state_controller: Outbox<State>,
    pub forces: Inbox<Forces>,
    pub sleeper: Sleeper,
    pub wake_aero: Waker,
    pub wake_controller: Waker,
    pub status: Outbox<Status>,
}

/// Open own ports, wait up to `timeout` for the peers' ports, then connect the wake-ups.
fn wakers(bus: &Bus, targets: &[Role], timeout: Duration) -> Result<Vec<Waker>, WaitError> {
    wait_for_peers(bus, targets, timeout)?;
    let mut out = Vec::new();
    for &t in targets {
        let w = bus.waker(t)?.ok_or_else(|| WaitError::NotReady(format!("{t} has no wake-up listener any more")))?;
        out.push(w);
    }
    Ok(out)
}

impl DynamicsPorts {
    pub fn open(bus: &Bus, timeout: Duration) -> Result<DynamicsPorts, WaitError> {
        let state_aero = bus.outbox::<State>(Stream::StateToAero)?;
        let state_controller = bus.outbox::<State>(Stream::StateToController)?;
        let forces = bus.inbox::<Forces>(Stream::Forces)?;
        let sleeper = bus.sleeper()?;
        let status = bus.outbox::<Status>(Stream::Status(Role::Dynamics))?;
        let mut w = wakers(bus, &[Role::Aero, Role::Controller], timeout)?;
        let wake_controller = w.pop().expect("two wakers");
        let wake_aero = w.pop().expect("two wakers");
        state_aero.update_connections();
        state_controller.update_connections();
        Ok(DynamicsPorts { state_aero, state_controller, forces, sleeper, wake_aero, wake_controller, status })
    }
}

/// The dynamics service's lockstep loop. Writes every output row to `rec`; on any end it tells the peers it stops
/// and flushes the recorder.
pub fn run_dynamics<W: Write>(
    core: &mut dyn DynamicsCore,
    p: &mut DynamicsPorts,
    sched: &Schedule,
    rec: &mut TrajectoryRecorder<W>,
    policy: &WaitPolicy,
) -> (ServiceStats, Result<(), LoopError>) {
    let mut stats = ServiceStats { role: "dynamics".into(), mode: "lockstep".into(), ..Default::default() };
    let mut clock = Clock::new();
    let start = Instant::now();
    let status_every = (sched.dynamics_hz / STATUS_HZ).max(1);
    let mut state = State::default();
    let mut forces = Forces::default();
    let mut body = || -> Result<(), LoopError> {
        for k in 0..=sched.total_ticks {
            if signals::stop_requested() {
                return Err(WaitError::Stopped(stop_reason()).into());
            }
            let plan = sched.plan(k);
            let t_ns = sched.sim_time_ns(k);
            let t = sched.time_s(k);
            if plan.state || plan.output {
                core.fill_state(&mut state);
            }
            if plan.controller {
                p.state_controller.send(&mut state, k, t_ns, 0)?;
                p.wake_controller.wake_if_sleeping()?;
            }
            if plan.aero {
                p.state_aero.send(&mut state, k, t_ns, 0)?;
                p.wake_aero.wake_if_sleeping()?;
                let t0 = Instant::now();
                forces = *wait_step(&mut p.forces, k, &mut p.sleeper, policy)?;
                let t1 = Instant::now();
                clock.wait += t1 - t0;
                core.apply_forces(&forces).map_err(core_err(Role::Dynamics, t))?;
                clock.compute += t1.elapsed();
            }
            if plan.output {
                rec.write_row(t, &state, &forces)?;
            }
            stats.steps = k + 1;
            if k % status_every == 0 {
                stats.sent = p.state_aero.sent + p.state_controller.sent;
                stats.received = p.forces.received;
                let mut s = status_msg(Role::Dynamics, phase::RUNNING, &stats, 0);
                p.status.send(&mut s, k, t_ns, 0)?;
            }
            if plan.integrate {
                let t0 = Instant::now();
                core.integrate(sched.dt_s).map_err(core_err(Role::Dynamics, t))?;
                clock.compute += t0.elapsed();
            }
        }
        Ok(())
    };
    let mut result = body();
    // Tell the peers, whatever happened; then make sure every recorded row is on disk.
    let flags = stop_flags(&result);
    let end = sched.total_ticks + 1;
    let mut stop = State::default();
    let _ = p.state_controller.send(&mut stop, end, sched.sim_time_ns(end), flags);
    let _ = p.state_aero.send(&mut stop, end, sched.sim_time_ns(end), flags);
    let _ = p.wake_controller.wake();
    let _ = p.wake_aero.wake();
    if let Err(e) = rec.flush()
        && result.is_ok() {
            result = Err(e.into());
        }
    stats.sent = p.state_aero.sent + p.state_controller.sent;
    stats.received = p.forces.received;
    stats.dropped = p.forces.dropped;
    stats.add_inbox(&p.forces);
    stats.sleeps = p.sleeper.sleeps;
    stats.wakeups_sent = p.wake_aero.wakeups + p.wake_controller.wakeups;
    finish_stats(&mut stats, start, clock.compute, clock.wait, &result);
    let ph = if result.is_ok() { phase::FINISHED } else { phase::FAILED };
    let mut s = status_msg(Role::Dynamics, ph, &stats, 0);
    let _ = p.status.send(&mut s, stats.steps, sched.sim_time_ns(stats.steps), FLAG_STOP);
    (stats, result)
}

// ------------------------------------------------------------------------------------------------ aero

/// The aero service's ports.
pub struct AeroPorts {
    pub state: Inbox<State>,
    pub flaps: Inbox<FlapCommand>,
    pub forces: Outbox<Forces>,
    pub sleeper: Sleeper,
    pub wake_dynamics: Waker,
    pub status: Outbox<Status>,
}

impl AeroPorts {
    pub fn open(bus: &Bus, timeout: Duration) -> Result<AeroPorts, WaitError> {
        let state = bus.inbox::<State>(Stream::StateToAero)?;
        let flaps = bus.inbox::<FlapCommand>(Stream::Flaps)?;
        let forces = bus.outbox::<Forces>(Stream::Forces)?;
        let sleeper = bus.sleeper()?;
        let status = bus.outbox::<Status>(Stream::Status(Role::Aero))?;
        let mut w = wakers(bus, &[Role::Dynamics, Role::Controller], timeout)?;
        w.pop();
        let wake_dynamics = w.pop().expect("waker");
        forces.update_connections();
        Ok(AeroPorts { state, flaps, forces, sleeper, wake_dynamics, status })
    }
}

/// The aero service's lockstep loop.
pub fn run_aero(
    core: &mut dyn AeroCore,
    p: &mut AeroPorts,
    sched: &Schedule,
    policy: &WaitPolicy,
) -> (ServiceStats, Result<(), LoopError>) {
    let mut stats = ServiceStats { role: "aero".into(), mode: "lockstep".into(), ..Default::default() };
    p.flaps.set_validation(OnInvalid::Fail, core.flap_limits());
    let mut clock = Clock::new();
    let start = Instant::now();
    let status_every = (sched.dynamics_hz / STATUS_HZ).max(1);
    let mut forces = Forces::default();
    let mut body = || -> Result<(), LoopError> {
        let mut k = 0;
        while k <= sched.total_ticks {
            if signals::stop_requested() {
                return Err(WaitError::Stopped(stop_reason()).into());
            }
            let plan = sched.plan(k);
            let t0 = Instant::now();
            let state = *wait_step(&mut p.state, k, &mut p.sleeper, policy)?;
            if p.flaps.latest().is_none_or(|f| f.header.step != plan.flap_step) {
                wait_step(&mut p.flaps, plan.flap_step, &mut p.sleeper, policy)?;
            }
            let flaps = *p.flaps.latest().expect("waited");
            let t1 = Instant::now();
            clock.wait += t1 - t0;
            core.evaluate(&state, &flaps, &mut forces).map_err(core_err(Role::Aero, sched.time_s(k)))?;
            clock.compute += t1.elapsed();
            p.forces.send(&mut forces, k, sched.sim_time_ns(k), 0)?;
            p.wake_dynamics.wake_if_sleeping()?;
            stats.steps += 1;
            if k % status_every == 0 {
                stats.sent = p.forces.sent;
                stats.received = p.state.received + p.flaps.received;
                let mut s = status_msg(Role::Aero, phase::RUNNING, &stats, 0);
                p.status.send(&mut s, k, sched.sim_time_ns(k), 0)?;
            }
            k += sched.aero_every;
        }
        Ok(())
    };
    let result = body();
    if result.is_ok() {
        wait_for_stop(&mut p.state, &mut p.sleeper, Duration::from_secs(10));
    } else {
        let mut stop = Forces::default();
        let _ = p.forces.send(&mut stop, u64::MAX, 0, stop_flags(&result));
        let _ = p.wake_dynamics.wake();
    }
    stats.sent = p.forces.sent;
    stats.received = p.state.received + p.flaps.received;
    stats.dropped = p.state.dropped + p.flaps.dropped;
    stats.add_inbox(&p.state);
    stats.add_inbox(&p.flaps);
    stats.sleeps = p.sleeper.sleeps;
    stats.wakeups_sent = p.wake_dynamics.wakeups;
    finish_stats(&mut stats, start, clock.compute, clock.wait, &result);
    let mut s = status_msg(Role::Aero, if result.is_ok() { phase::FINISHED } else { phase::FAILED }, &stats, 0);
    let _ = p.status.send(&mut s, 0, 0, FLAG_STOP);
    (stats, result)
}

// ------------------------------------------------------------------------------------------------ controller

/// The controller service's ports.
pub struct ControllerPorts {
    pub state: Inbox<State>,
    pub flaps: Outbox<FlapCommand>,
    pub sleeper: Sleeper,
    pub wake_aero: Waker,
    pub status: Outbox<Status>,
}

impl ControllerPorts {
    pub fn open(bus: &Bus, timeout: Duration) -> Result<ControllerPorts, WaitError> {
        let state = bus.inbox::<State>(Stream::StateToController)?;
        let flaps = bus.outbox::<FlapCommand>(Stream::Flaps)?;
        let sleeper = bus.sleeper()?;
        let status = bus.outbox::<Status>(Stream::Status(Role::Controller))?;
        let mut w = wakers(bus, &[Role::Dynamics, Role::Aero], timeout)?;
        let wake_aero = w.pop().expect("waker");
        flaps.update_connections();
        Ok(ControllerPorts { state, flaps, sleeper, wake_aero, status })
    }
}

/// The controller service's lockstep loop.
pub fn run_controller(
    core: &mut dyn ControllerCore,
    p: &mut ControllerPorts,
    sched: &Schedule,
    policy: &WaitPolicy,
) -> (ServiceStats, Result<(), LoopError>) {
    let mut stats = ServiceStats { role: "controller".into(), mode: "lockstep".into(), ..Default::default() };
    let mut clock = Clock::new();
    let start = Instant::now();
    let status_every = (sched.dynamics_hz / STATUS_HZ).max(1);
    let mut flaps = FlapCommand::default();
    let mut body = || -> Result<(), LoopError> {
        let mut k = 0;
        while k <= sched.total_ticks {
            if signals::stop_requested() {
                return Err(WaitError::Stopped(stop_reason()).into());
            }
            let t0 = Instant::now();
            let state = *wait_step(&mut p.state, k, &mut p.sleeper, policy)?;
            let t1 = Instant::now();
            clock.wait += t1 - t0;
            let t = sched.time_s(k);
            core.step(t, &state, &mut flaps).map_err(core_err(Role::Controller, t))?;
            clock.compute += t1.elapsed();
            p.flaps.send(&mut flaps, k, sched.sim_time_ns(k), 0)?;
            p.wake_aero.wake_if_sleeping()?;
            stats.steps += 1;
            if k % status_every == 0 {
                stats.sent = p.flaps.sent;
                stats.received = p.state.received;
                let mut s = status_msg(Role::Controller, phase::RUNNING, &stats, 0);
                p.status.send(&mut s, k, sched.sim_time_ns(k), 0)?;
            }
            k += sched.controller_every;
        }
        Ok(())
    };
    let result = body();
    if result.is_ok() {
        wait_for_stop(&mut p.state, &mut p.sleeper, Duration::from_secs(10));
    } else {
        let mut stop = FlapCommand::default();
        let _ = p.flaps.send(&mut stop, u64::MAX, 0, stop_flags(&result));
        let _ = p.wake_aero.wake();
    }
    stats.sent = p.flaps.sent;
    stats.received = p.state.received;
    stats.dropped = p.state.dropped;
    stats.add_inbox(&p.state);
    stats.sleeps = p.sleeper.sleeps;
    stats.wakeups_sent = p.wake_aero.wakeups;
    finish_stats(&mut stats, start, clock.compute, clock.wait, &result);
    let mut s = status_msg(Role::Controller, if result.is_ok() { phase::FINISHED } else { phase::FAILED }, &stats, 0);
    let _ = p.status.send(&mut s, 0, 0, FLAG_STOP);
    (stats, result)
}

// ------------------------------------------------------------------------------------------------ in-process

fn header<M: Message>(k: u64, sched: &Schedule, producer: Role) -> crate::messages::Header {
    crate::messages::Header {
        schema_hash: M::SCHEMA_HASH,
        seq: 0,
        step: k,
        sim_time_ns: sched.sim_time_ns(k),
        producer: producer.id(),
        flags: 0,
    }
}

/// Where the in-process runner's time goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bucket {
    Dynamics = 0,
    Aero = 1,
    Controller = 2,
    /// Recording, progress and the loop itself.
    Idle = 3,
}

/// Time per [`Bucket`], with the clock read only when the bucket changes. The clock is the CPU's time-stamp
/// counter where there is one (x86-64: `rdtsc`, a few nanoseconds, where `Instant::now` costs 20-35 here and
/// was read 50 000 times per default flight); the counts are turned into time at the end against `Instant`
/// over the whole run (the counter runs at a constant rate: `constant_tsc`).
struct Buckets {
    ticks: [u64; 4],
    current: Bucket,
    mark: u64,
    start_ticks: u64,
    start: Instant,
}

/// A monotonic count: the time-stamp counter on x86-64, nanoseconds since `base` elsewhere.
#[inline(always)]
fn ticks(base: &Instant) -> u64 {
    #[cfg(target_arch = "x86_64")]
    {
        let _ = base;
        // SAFETY: `rdtsc` exists on every x86-64 CPU and has no preconditions.
        #[allow(unused_unsafe)]
        unsafe {
            std::arch::x86_64::_rdtsc()
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        base.elapsed().as_nanos() as u64
    }
}

impl Buckets {
    fn new() -> Buckets {
        let start = Instant::now();
        let t = ticks(&start);
        Buckets { ticks: [0; 4], current: Bucket::Idle, mark: t, start_ticks: t, start }
    }

    /// Charge the time since the last switch to the current bucket and make `to` current (no clock read if
    /// `to` is current already).
    #[inline]
    fn switch(&mut self, to: Bucket) {
        if to != self.current {
            let now = ticks(&self.start);
            self.ticks[self.current as usize] += now.saturating_sub(self.mark);
            self.mark = now;
            self.current = to;
        }
    }

    /// Close the current bucket and give each bucket's time, `[Dynamics, Aero, Controller, Idle]`.
    fn finish(&mut self) -> [Duration; 4] {
        self.switch(if self.current == Bucket::Idle { Bucket::Dynamics } else { Bucket::Idle });
        let elapsed = self.start.elapsed();
        let total = ticks(&self.start).saturating_sub(self.start_ticks).max(1) as f64;
        self.ticks.map(|t| elapsed.mul_f64(t as f64 / total))
    }
}

/// What the in-process run did.
#[derive(Debug, Clone, Default)]
pub struct InProcessStats {
    pub ticks: u64,
    pub aero_steps: u64,
    pub controller_steps: u64,
    pub dynamics_time_s: f64,
    pub aero_time_s: f64,
    pub controller_time_s: f64,
    pub wall_time_s: f64,
}

/// Rows per batch handed from the in-process loop to its writer thread, and batches in circulation.
const ROWS_PER_BATCH: usize = 128;
const BATCHES: usize = 6;

/// One output row as the loop saw it: what [`TrajectoryRecorder::write_row`] takes.
#[derive(Clone, Copy)]
struct Row {
    t_s: f64,
    state: State,
    forces: Forces,
}

/// The loop's side of the writer thread: rows collect in a batch; a full batch goes to the writer, and an
/// empty one comes back. All batches are allocated before the loop, so recording allocates nothing.
struct RowSender {
    batch: Vec<Row>,
    full: std::sync::mpsc::SyncSender<Vec<Row>>,
    empty: std::sync::mpsc::Receiver<Vec<Row>>,
}

/// The writer thread is gone (it failed writing; its error comes from `join`).
struct WriterGone;

impl RowSender {
    #[inline]
    fn push(&mut self, row: Row) -> Result<(), WriterGone> {
        self.batch.push(row);
        if self.batch.len() == ROWS_PER_BATCH {
            self.send()?;
            self.batch = self.empty.recv().map_err(|_| WriterGone)?;
        }
        Ok(())
    }

    fn send(&mut self) -> Result<(), WriterGone> {
        let batch = std::mem::take(&mut self.batch);
        self.full.send(batch).map_err(|_| WriterGone)
    }
}

/// All three cores in this process, plain function calls, the same schedule and the same message structs as the
/// three-process run. `progress(k)` is called ten times per simulated second. Stops at a signal (rows so far
/// are flushed).
///
/// The rows are formatted and written by a second thread (formatting a row, 33 shortest round-trip decimals,
/// costs as much as two aero evaluations): the loop copies each row into a batch, the thread writes the
/// batches through `rec` in order, so the file has the same bytes. A write error stops the loop at the next
/// full batch and is returned.
pub fn run_in_process<W: Write + Send>(
    sched: &Schedule,
    dynamics: &mut dyn DynamicsCore,
    aero: &mut dyn AeroCore,
    controller: &mut dyn ControllerCore,
    rec: &mut TrajectoryRecorder<W>,
    progress: &mut dyn FnMut(u64),
) -> (InProcessStats, Result<(), LoopError>) {
    let mut st = InProcessStats::default();
    let start = Instant::now();
    let status_every = (sched.dynamics_hz / STATUS_HZ).max(1);
    let mut state = State::default();
    let mut flaps = FlapCommand::default();
    let mut forces = Forces::default();
    // Time is charged to the phase that was running: the clock is read only when the loop switches from one
    // bucket to another, so the three dynamics-only ticks between two aero ticks cost no clock read (a clock
    // read costs about as much as a fill_state here). Recording and progress go to `Bucket::Idle`.
    let mut clock = Buckets::new();
    let mut to_status = 0u64;
    let (full_tx, full_rx) = std::sync::mpsc::sync_channel::<Vec<Row>>(BATCHES);
    let (empty_tx, empty_rx) = std::sync::mpsc::channel::<Vec<Row>>();
    for _ in 1..BATCHES {
        let _ = empty_tx.send(Vec::with_capacity(ROWS_PER_BATCH));
    }
    let mut rows = RowSender { batch: Vec::with_capacity(ROWS_PER_BATCH), full: full_tx, empty: empty_rx };
    let mut body = |rows: &mut RowSender| -> Result<(), LoopError> {
        for (k, plan) in sched.ticks() {
            if signals::stop_requested() {
                return Err(WaitError::Stopped(stop_reason()).into());
            }
            if plan.state || plan.output {
                clock.switch(Bucket::Dynamics);
                if plan.controller || plan.output {
                    dynamics.fill_state(&mut state);
                } else {
                    dynamics.fill_state_for_aero(&mut state);
                }
                // The same header fields a core would see over the bus (only `seq` differs: not for cores).
                state.header = header::<State>(k, sched, Role::Dynamics);
            }
            if plan.controller {
                clock.switch(Bucket::Controller);
                let t = sched.time_s(k);
                controller.step(t, &state, &mut flaps).map_err(core_err(Role::Controller, t))?;
                flaps.header = header::<FlapCommand>(k, sched, Role::Controller);
                st.controller_steps += 1;
            }
            if plan.aero {
                clock.switch(Bucket::Aero);
                aero.evaluate(&state, &flaps, &mut forces).map_err(|e| core_err(Role::Aero, sched.time_s(k))(e))?;
                forces.header = header::<Forces>(k, sched, Role::Aero);
                clock.switch(Bucket::Dynamics);
                dynamics.apply_forces(&forces).map_err(|e| core_err(Role::Dynamics, sched.time_s(k))(e))?;
                st.aero_steps += 1;
            }
            if plan.output {
                clock.switch(Bucket::Idle);
                if rows.push(Row { t_s: sched.time_s(k), state, forces }).is_err() {
                    return Ok(()); // the writer's error is the result
                }
            }
            if to_status == 0 {
                clock.switch(Bucket::Idle);
                progress(k);
                to_status = status_every;
            }
            to_status -= 1;
            st.ticks = k + 1;
            if plan.integrate {
                clock.switch(Bucket::Dynamics);
                dynamics.integrate(sched.dt_s).map_err(|e| core_err(Role::Dynamics, sched.time_s(k))(e))?;
            }
        }
        Ok(())
    };
    let (mut result, written) = std::thread::scope(|scope| {
        let writer = scope.spawn(move || -> std::io::Result<()> {
            for mut batch in full_rx {
                for r in &batch {
                    rec.write_row(r.t_s, &r.state, &r.forces)?;
                }
                batch.clear();
                let _ = empty_tx.send(batch);
            }
            rec.flush()
        });
        let result = body(&mut rows);
        // The rows so far, then the end of the stream: the writer writes them, flushes and ends.
        let _ = rows.send();
        drop(rows);
        let written = writer.join().unwrap_or_else(|_| Err(std::io::Error::other("the trajectory writer panicked")));
        (result, written)
    });
    if let Err(e) = written
        && result.is_ok() {
            result = Err(e.into());
        }
    let [dynamics_time, aero_time, controller_time, _] = clock.finish();
    st.dynamics_time_s = dynamics_time.as_secs_f64();
    st.aero_time_s = aero_time.as_secs_f64();
    st.controller_time_s = controller_time.as_secs_f64();
    st.wall_time_s = start.elapsed().as_secs_f64();
    (st, result)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Rates;

    /// A falling point mass: enough state to make every row different.
    struct Fall(f64, f64);
    impl DynamicsCore for Fall {
        fn fill_state(&mut self, out: &mut State) {
            out.pos_ned = [0.0, 0.0, self.0];
            out.vel_body = [0.0, 0.0, self.1];
        }
        fn apply_forces(&mut self, _: &Forces) -> Result<(), CoreError> {
            Ok(())
        }
        fn integrate(&mut self, dt: f64) -> Result<(), CoreError> {
            self.0 += dt * self.1;
            self.1 += dt * 9.81;
            Ok(())
        }
    }
    struct NoAero;
    impl AeroCore for NoAero {
        fn evaluate(&mut self, s: &State, _: &FlapCommand, out: &mut Forces) -> Result<(), CoreError> {
            out.force_body = [0.0, 0.0, -0.1 * s.vel_body[2]];
            Ok(())
        }
    }
    struct NoController;
    impl ControllerCore for NoController {
        fn step(&mut self, _: f64, _: &State, _: &mut FlapCommand) -> Result<(), CoreError> {
            Ok(())
        }
    }

    /// Accepts `room` bytes, then fails every write.
    struct Full {
        room: usize,
        got: Vec<u8>,
    }
    impl Write for Full {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            if self.got.len() + buf.len() > self.room {
                return Err(std::io::Error::new(std::io::ErrorKind::StorageFull, "disk full"));
            }
            self.got.extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    fn run(room: usize) -> (InProcessStats, Result<(), LoopError>, Vec<u8>) {
        // 20 s at 1000 Hz, a row every 10 ticks: 2001 rows, 16 batches.
        let sched = Schedule::new(&Rates::default(), 20.0).unwrap();
        let mut rec = TrajectoryRecorder::new(Full { room, got: Vec::new() }, &[]).unwrap();
        let (st, r) = run_in_process(&sched, &mut Fall(-100.0, 0.0), &mut NoAero, &mut NoController, &mut rec, &mut |_| {});
        let got = match rec.into_inner() {
            Ok(w) => w.got,
            Err(_) => Vec::new(),
        };
        (st, r, got)
    }

    /// Every row reaches the file through the writer thread, in order; a write error ends the run with that error.
    #[test]
    fn writer_thread_writes_every_row_and_reports_a_write_error() {
        let (st, r, got) = run(usize::MAX);
        r.unwrap();
        assert_eq!(st.ticks, 20_001);
        let text = String::from_utf8(got).unwrap();
        let times: Vec<f64> = text.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
        assert_eq!(times.len(), 2001);
        assert!(times.iter().enumerate().all(|(i, t)| *t == (i as u64 * 10_000_000) as f64 / 1e9));
        // Room for the header and part of the first 64 KiB: the recorder's buffer fails to drain.
        let (st, r, _) = run(100_000);
        match r {
            Err(LoopError::Io(e)) => assert_eq!(e.kind(), std::io::ErrorKind::StorageFull),
            other => panic!("{other:?}"),
        }
        assert!(st.ticks < 20_001, "the loop stopped early: {} ticks", st.ticks);
    }
}
