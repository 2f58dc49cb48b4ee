//! The iceoryx2 side: one node per service, the message streams, and the wake-up machinery.
//!
//! Every pub-sub stream has one producer and one consumer, a queue of one sample with safe overflow (a new sample
//! replaces an unread one: "latest sample" in real-time mode; in lockstep the schedule guarantees the consumer has
//! read a sample before the next one is sent) and a history of one (a late or restarted subscriber gets the
//! newest sample). All services build their ports with this code, so the QoS always matches.
//!
//! Wake-ups: a consumer that has spun for its budget without a sample writes the step it waits for into its own
//! one-entry blackboard `nuri/sleeping/<role>` and sleeps on its event `nuri/wake/<role>`. A producer, after
//! sending, reads that entry and notifies only if the consumer sleeps, so the hot path of a run where everyone is
//! awake makes no system call. Both sides put a sequentially consistent fence between their store and their load
//! (Dekker's pattern), and every sleep has a short timeout as a second line of defence.

use std::sync::atomic::{Ordering, fence};
use std::time::Duration;

use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::reader::EntryHandle;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::writer::EntryHandleMut;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{blackboard, event, publish_subscribe};

use crate::messages::{FLAG_STOP, Header, Message, Role, State};
use crate::naming::RunNaming;
use crate::validate::{Invalid, Limits};

/// The transport used by every service.
pub type Ipc = ipc::Service;

/// A message stream of a run: its service name, message type, producer and consumer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// `State`, dynamics -> aero.
    StateToAero,
    /// `State`, dynamics -> controller.
    StateToController,
    /// `Forces`, aero -> dynamics.
    Forces,
    /// `FlapCommand`, controller -> aero.
    Flaps,
    /// `Status` of a role, to the launcher (and anyone watching).
    Status(Role),
}

impl Stream {
    /// The data streams of the lockstep loop, in schedule order.
    pub const DATA: [Stream; 4] = [Stream::StateToController, Stream::Flaps, Stream::StateToAero, Stream::Forces];

    pub fn service_name(self) -> String {
        match self {
            Stream::StateToAero => "nuri/state/aero".into(),
            Stream::StateToController => "nuri/state/controller".into(),
            Stream::Forces => "nuri/forces".into(),
            Stream::Flaps => "nuri/flaps".into(),
            Stream::Status(r) => RunNaming::status_topic(r),
        }
    }

    pub fn type_name(self) -> &'static str {
        match self {
            Stream::StateToAero | Stream::StateToController => State::TYPE_NAME,
            Stream::Forces => crate::messages::Forces::TYPE_NAME,
            Stream::Flaps => crate::messages::FlapCommand::TYPE_NAME,
            Stream::Status(_) => crate::messages::Status::TYPE_NAME,
        }
    }

    pub fn producer(self) -> Role {
        match self {
            Stream::StateToAero | Stream::StateToController => Role::Dynamics,
            Stream::Forces => Role::Aero,
            Stream::Flaps => Role::Controller,
            Stream::Status(r) => r,
        }
    }

    /// The consumer (None for status streams: whoever watches).
    pub fn consumer(self) -> Option<Role> {
        match self {
            Stream::StateToAero | Stream::Flaps => Some(Role::Aero),
            Stream::StateToController => Some(Role::Controller),
            Stream::Forces => Some(Role::Dynamics),
            Stream::Status(_) => None,
        }
    }
}

/// Everything that can go wrong on the bus.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error(transparent)]
    Naming(#[from] crate::naming::NamingError),
    #[error("iceoryx2: cannot {what}: {detail}")]
    Iceoryx { what: String, detail: String },
    #[error(
        "{stream} carries {type_name} with schema hash {found:#018x} from producer {producer}, this build expects \
         {expected:#018x}: the participants were built from different message layouts (see `nuri services`)"
    )]
    SchemaMismatch { stream: String, type_name: &'static str, expected: u64, found: u64, producer: u32 },
    #[error(
        "{stream} carries an invalid {type_name} (seq {seq}, step {step}, producer {producer}): {invalid}; \
         lockstep refuses it rather than run on a held value"
    )]
    Invalid {
        stream: String,
        type_name: &'static str,
        seq: u64,
        step: u64,
        producer: u32,
        invalid: crate::validate::Invalid,
    },
    #[error("cannot create the run directory {path}: {source}")]
    RunDir { path: String, source: std::io::Error },
}

fn ice<E: std::fmt::Debug>(what: impl Into<String>) -> impl FnOnce(E) -> BusError {
    let what = what.into();
    move |e| BusError::Iceoryx { what, detail: format!("{e:?}") }
}

/// One service's connection to a run: an iceoryx2 node in the run's namespace, iceoryx2's signal handlers off.
pub struct Bus {
    node: Node<Ipc>,
    naming: RunNaming,
    role: Role,
}

impl Bus {
    /// Join run `naming` as `role` (creates the run's directories). Creating the node also removes the
    /// resources of dead nodes of this run (iceoryx2's dead-node cleanup).
    pub fn open(naming: &RunNaming, role: Role) -> Result<Bus, BusError> {
        Bus::open_named(naming, role, role.name())
    }

    /// Join as an observer named `nuri-<name>` (the launcher); `role` is only used for headers it would send.
    pub fn open_named(naming: &RunNaming, role: Role, name: &str) -> Result<Bus, BusError> {
        let root = naming.iceoryx_root();
        std::fs::create_dir_all(&root)
            .map_err(|source| BusError::RunDir { path: root.display().to_string(), source })?;
        let cfg = naming.iceoryx_config()?;
        let name = format!("nuri-{name}");
        let node_name: NodeName = name.as_str().try_into().map_err(ice(format!("name a node {name}")))?;
        // The pid file marks the run as alive for `cleanup_stale_runs` of later launches.
        let _ = std::fs::write(naming.run_dir().join(format!("{name}.pid")), std::process::id().to_string());
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&cfg)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(ice(format!("create node {name} in run {}", naming.run_id())))?;
        Ok(Bus { node, naming: naming.clone(), role })
    }

    pub fn role(&self) -> Role {
        self.role
    }

    pub fn naming(&self) -> &RunNaming {
        &self.naming
    }

    pub fn node(&self) -> &Node<Ipc> {
        &self.node
    }

    fn service_name(name: &str) -> Result<ServiceName, BusError> {
        name.try_into().map_err(ice(format!("name a service {name}")))
    }

    /// The pub-sub service of a stream, with the QoS every participant uses.
    pub fn pubsub<M: Message>(&self, stream: Stream) -> Result<publish_subscribe::PortFactory<Ipc, M, ()>, BusError> {
        let name = stream.service_name();
        self.node
            .service_builder(&Self::service_name(&name)?)
            .publish_subscribe::<M>()
            .history_size(1)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(1)
            .enable_safe_overflow(true)
            .max_publishers(2)
            .max_subscribers(4)
            .max_nodes(8)
            .open_or_create()
            .map_err(ice(format!("open the service {name} ({})", M::TYPE_NAME)))
    }

    fn event_service(&self, name: &str) -> Result<event::PortFactory<Ipc>, BusError> {
        self.node
            .service_builder(&Self::service_name(name)?)
            .event()
            .max_notifiers(8)
            .max_listeners(2)
            .max_nodes(8)
            .open_or_create()
            .map_err(ice(format!("open the event service {name}")))
    }

    /// A sending end; `role` is written as the producer into every header.
    pub fn outbox<M: Message>(&self, stream: Stream) -> Result<Outbox<M>, BusError> {
        let service = self.pubsub::<M>(stream)?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(ice(format!("create a publisher on {}", stream.service_name())))?;
        Ok(Outbox { publisher, service, stream, producer: self.role.id(), seq: 0, sent: 0 })
    }

    /// A receiving end.
    pub fn inbox<M: Message>(&self, stream: Stream) -> Result<Inbox<M>, BusError> {
        let service = self.pubsub::<M>(stream)?;
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(ice(format!("create a subscriber on {}", stream.service_name())))?;
        Ok(Inbox {
            subscriber,
            service,
            stream,
            latest: M::default(),
            has: false,
            last_seq: 0,
            received: 0,
            dropped: 0,
            limits: Limits::default(),
            on_invalid: OnInvalid::Fail,
            rejected: 0,
            out_of_order: 0,
            last_rejection: None,
            origin: None,
            arrivals: 0,
            producer_restarts: 0,
        })
    }

    /// This service's side of the wake-up: its sleep flag (blackboard, created first) and its listener.
    pub fn sleeper(&self) -> Result<Sleeper, BusError> {
        let bb_name = RunNaming::sleep_topic(self.role);
        let board = self
            .node
            .service_builder(&Self::service_name(&bb_name)?)
            .blackboard_creator::<u64>()
            .add::<u64>(0, 0)
            .max_readers(4)
            .max_nodes(8)
            .create()
            .map_err(ice(format!("create the blackboard {bb_name}")))?;
        let writer = board.writer_builder().create().map_err(ice(format!("write {bb_name}")))?;
        let flag = writer.entry::<u64>(&0).map_err(ice(format!("open the entry of {bb_name}")))?;
        let ev_name = RunNaming::wake_topic(self.role);
        let event = self.event_service(&ev_name)?;
        let listener = event.listener_builder().create().map_err(ice(format!("listen on {ev_name}")))?;
        Ok(Sleeper { flag, listener, _board: board, _event: event, sleeps: 0 })
    }

    /// The producer's side of waking `target`. Fails with `Ok(None)` while `target` has no listener yet; a target
    /// without a sleep flag (an outside participant that did not create one) is notified after every send.
    pub fn waker(&self, target: Role) -> Result<Option<Waker>, BusError> {
        let ev_name = RunNaming::wake_topic(target);
        let event = self.event_service(&ev_name)?;
        if event.dynamic_config().number_of_listeners() == 0 {
            return Ok(None);
        }
        let notifier = event.notifier_builder().create().map_err(ice(format!("notify on {ev_name}")))?;
        let bb_name = RunNaming::sleep_topic(target);
        let flag = match self.node.service_builder(&Self::service_name(&bb_name)?).blackboard_opener::<u64>().open() {
            Ok(board) => {
                let reader = board.reader_builder().create().map_err(ice(format!("read {bb_name}")))?;
                Some(reader.entry::<u64>(&0).map_err(ice(format!("open the entry of {bb_name}")))?)
            }
            Err(_) => None,
        };
        Ok(Some(Waker { notifier, flag, _event: event, wakeups: 0 }))
    }

    /// Number of publishers and subscribers currently on a stream.
    pub fn stream_ports<M: Message>(&self, stream: Stream) -> Result<(usize, usize), BusError> {
        let s = self.pubsub::<M>(stream)?;
        Ok((s.dynamic_config().number_of_publishers(), s.dynamic_config().number_of_subscribers()))
    }

    /// Number of listeners on `role`'s wake-up event.
    pub fn wake_listeners(&self, role: Role) -> Result<usize, BusError> {
        Ok(self.event_service(&RunNaming::wake_topic(role))?.dynamic_config().number_of_listeners())
    }
}

/// The sending end of a stream; fills the header of every message.
pub struct Outbox<M: Message> {
    publisher: Publisher<Ipc, M, ()>,
    service: publish_subscribe::PortFactory<Ipc, M, ()>,
    stream: Stream,
    producer: u32,
    seq: u64,
    /// Messages sent.
    pub sent: u64,
}

impl<M: Message> Outbox<M> {
    /// Fill the header (schema hash, next sequence number, step, time, producer, flags) and send a copy.
    #[inline]
    pub fn send(&mut self, msg: &mut M, step: u64, sim_time_ns: u64, flags: u32) -> Result<(), BusError> {
        self.seq += 1;
        *msg.header_mut() =
            Header { schema_hash: M::SCHEMA_HASH, seq: self.seq, step, sim_time_ns, producer: self.producer, flags };
        self.publisher.send_copy(*msg).map_err(ice(format!("send on {}", self.stream.service_name())))?;
        self.sent += 1;
        Ok(())
    }

    /// Look for new subscribers now (sends do this too).
    pub fn update_connections(&self) {
        let _ = self.publisher.update_connections();
    }

    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    pub fn stream(&self) -> Stream {
        self.stream
    }
}

/// The receiving end of a stream: keeps the newest valid sample, checks schema hashes, counts gaps.
pub struct Inbox<M: Message> {
    subscriber: Subscriber<Ipc, M, ()>,
    service: publish_subscribe::PortFactory<Ipc, M, ()>,
    stream: Stream,
    latest: M,
    has: bool,
    last_seq: u64,
    /// Samples received.
    pub received: u64,
    /// Samples lost before they were read (sequence gaps).
    pub dropped: u64,
    limits: Limits,
    on_invalid: OnInvalid,
    /// Samples refused by validation (real-time mode; lockstep fails instead).
    pub rejected: u64,
    /// Samples whose `seq` was not newer than the last one taken (ignored, never applied backwards).
    pub out_of_order: u64,
    /// The last refused sample: its step and why.
    pub last_rejection: Option<(u64, Invalid)>,
    /// The publisher of the last sample taken: another one is a restarted producer (a new sequence).
    origin: Option<UniquePublisherId>,
    /// Every sample that arrived, refused or ignored ones included: the producer is alive (liveness).
    pub arrivals: u64,
    /// Times a new publisher took over the stream (a producer that was restarted and rejoined).
    pub producer_restarts: u64,
}

/// What an inbox does with a sample that fails validation (`validate.rs`, `docs/protocol.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnInvalid {
    /// Lockstep: `poll` returns [`BusError::Invalid`]; the run ends naming the stream, field and value.
    Fail,
    /// Real-time: drop and count it; the newest valid sample stays the inbox's latest.
    Drop,
}

impl<M: Message> Inbox<M> {
    /// Take every queued sample, keep the newest. True if anything arrived. A sample with another schema hash is
    /// refused with an error naming both hashes.
    #[inline]
    pub fn poll(&mut self) -> Result<bool, BusError> {
        let mut got = false;
        loop {
            let sample = match self.subscriber.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(e) => return Err(ice(format!("receive on {}", self.stream.service_name()))(e)),
            };
            self.arrivals += 1;
            // A restarted producer (another publisher port) starts a new sequence, whatever its first `seq`: the
            // consumer may well have missed its seq 1 (queues of one).
            let origin = sample.origin();
            if self.origin.is_some_and(|o| o != origin) {
                self.last_seq = 0;
                self.producer_restarts += 1;
            }
            self.origin = Some(origin);
            let msg: &M = &sample;
            let h = *msg.header();
            if h.schema_hash != M::SCHEMA_HASH {
                return Err(BusError::SchemaMismatch {
                    stream: self.stream.service_name(),
                    type_name: M::TYPE_NAME,
                    expected: M::SCHEMA_HASH,
                    found: h.schema_hash,
                    producer: h.producer,
                });
            }
            // Never backwards: a sample not newer than the last one taken is counted and ignored. Seq 1 is a
            // producer's first message (a restarted producer starts a new sequence).
            if self.last_seq != 0 && h.seq <= self.last_seq && h.seq != 1 {
                self.out_of_order += 1;
                continue;
            }
            if h.flags & FLAG_STOP == 0
                && let Err(invalid) = msg.validate(&self.limits)
            {
                if self.on_invalid == OnInvalid::Fail {
                    return Err(BusError::Invalid {
                        stream: self.stream.service_name(),
                        type_name: M::TYPE_NAME,
                        seq: h.seq,
                        step: h.step,
                        producer: h.producer,
                        invalid,
                    });
                }
                self.rejected += 1;
                self.last_rejection = Some((h.step, invalid));
                self.last_seq = h.seq;
                continue;
            }
            if self.last_seq != 0 && h.seq > self.last_seq + 1 {
                self.dropped += h.seq - self.last_seq - 1;
            }
            self.last_seq = h.seq;
            self.latest = *msg;
            self.has = true;
            self.received += 1;
            got = true;
        }
        Ok(got)
    }

    /// Set the receive-side policy and limits (default: [`OnInvalid::Fail`], [`Limits::default`]).
    pub fn set_validation(&mut self, on_invalid: OnInvalid, limits: Limits) {
        self.on_invalid = on_invalid;
        self.limits = limits;
    }

    /// The newest sample received so far.
    #[inline]
    pub fn latest(&self) -> Option<&M> {
        if self.has { Some(&self.latest) } else { None }
    }

    /// True if the newest sample says its producer stops.
    pub fn producer_stopped(&self) -> bool {
        self.has && self.latest.header().flags & FLAG_STOP != 0
    }

    pub fn stream(&self) -> Stream {
        self.stream
    }

    /// Publishers on the stream, after removing the ports of dead processes (iceoryx2 dead-node cleanup).
    pub fn live_publishers(&self) -> usize {
        let _ = self.service.try_cleanup_dead_nodes();
        self.service.dynamic_config().number_of_publishers()
    }
}

/// The consumer's side of a wake-up: its sleep flag and its listener.
pub struct Sleeper {
    flag: EntryHandleMut<Ipc, u64, u64>,
    listener: Listener<Ipc>,
    _board: blackboard::PortFactory<Ipc, u64>,
    _event: event::PortFactory<Ipc>,
    /// How many times this service slept.
    pub sleeps: u64,
}

impl Sleeper {
    /// Say "I sleep, waiting for step `step`" (`u64::MAX` for any), then fence.
    #[inline]
    pub fn announce(&mut self, step: u64) {
        self.flag.update_with_copy(step.max(1));
        fence(Ordering::SeqCst);
    }

    /// Sleep until notified or `timeout`; drains pending notifications. Returns early on a signal.
    pub fn sleep(&mut self, timeout: Duration) -> Result<(), BusError> {
        self.sleeps += 1;
        match self.listener.timed_wait(|_| {}, timeout) {
            Ok(_) => Ok(()),
            // EINTR: a signal arrived; the caller checks the stop flag.
            Err(e) if crate::signals::stop_requested() => {
                let _ = e;
                Ok(())
            }
            Err(e) => Err(ice("wait for a wake-up")(e)),
        }
    }

    /// Say "awake" again.
    #[inline]
    pub fn awake(&mut self) {
        self.flag.update_with_copy(0);
    }

    /// Drop notifications that arrived while awake (they would only cause a spurious wake-up later).
    pub fn drain(&mut self) {
        let _ = self.listener.try_wait(|_| {});
    }
}

/// The producer's side of waking one consumer.
pub struct Waker {
    notifier: Notifier<Ipc>,
    flag: Option<EntryHandle<Ipc, u64, u64>>,
    _event: event::PortFactory<Ipc>,
    /// Notifications sent.
    pub wakeups: u64,
}

impl Waker {
    /// After a send: notify the consumer if it sleeps (or always, if it has no sleep flag).
    #[inline]
    pub fn wake_if_sleeping(&mut self) -> Result<(), BusError> {
        fence(Ordering::SeqCst);
        let sleeping = match &self.flag {
            Some(f) => *f.get() != 0,
            None => true,
        };
        if sleeping { self.wake() } else { Ok(()) }
    }

    /// Notify unconditionally (stop messages, tests).
    pub fn wake(&mut self) -> Result<(), BusError> {
        self.notifier.notify().map_err(ice("notify a peer"))?;
        self.wakeups += 1;
        Ok(())
    }
}

/// Is process `pid` alive (signal 0 reaches it)?
pub fn process_alive(pid: i32) -> bool {
    pid > 0 && (unsafe { libc::kill(pid, 0) } == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM))
}

/// Remove the leftovers of earlier runs whose processes are all gone (killed runs leave shared memory, sockets
/// and files): first iceoryx2's own dead-node cleanup in each run's namespace, then the run directory and
/// `/dev/shm/<prefix>*` (including iceoryx2's global management segment, which outlives every process by
/// design). Runs with a live process are left alone. Returns the run ids cleaned.
pub fn cleanup_stale_runs(base: &std::path::Path) -> Vec<String> {
    let mut cleaned = Vec::new();
    let Ok(dir) = std::fs::read_dir(base) else { return cleaned };
    let mut global_config_loaded = false;
    for entry in dir.flatten() {
        let run_id = entry.file_name().to_string_lossy().into_owned();
        let Ok(naming) = RunNaming::new(&run_id) else { continue };
        let pids: Vec<i32> = std::fs::read_dir(entry.path())
            .into_iter()
            .flatten()
            .flatten()
            .filter(|f| f.file_name().to_string_lossy().ends_with(".pid"))
            .filter_map(|f| std::fs::read_to_string(f.path()).ok()?.trim().parse().ok())
            .collect();
        if pids.iter().any(|&p| process_alive(p)) {
            continue;
        }
        if let Ok(cfg) = naming.iceoryx_config() {
            // A dead node whose details cannot be read is cleaned with iceoryx2's global config (node/mod.rs,
            // `try_remove_stale_resources`), whose first use warns on stderr that no config file was loaded.
            // Load it quietly: that node's files are in the run's namespace, which `remove_all` removes below.
            if !global_config_loaded {
                iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
                let _ = iceoryx2::config::Config::global_config();
                iceoryx2::prelude::set_log_level_from_env_or_default();
                global_config_loaded = true;
            }
            let _ = Node::<Ipc>::list(&cfg, |state| {
                if let NodeState::Dead(view) = state {
                    let _ = view.try_remove_stale_resources();
                }
                CallbackProgression::Continue
            });
        }
        if naming.remove_all().is_ok() {
            cleaned.push(run_id);
        }
    }
    cleaned
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::FlapCommand;

    /// A real stream (iceoryx2 shared memory): ordering by `seq`, and the two policies for a refused sample.
    #[test]
    fn inbox_ignores_old_samples_and_refuses_bad_ones() {
        /// Removes the run's shared memory even when an assertion fails.
        struct Cleanup(RunNaming);
        impl Drop for Cleanup {
            fn drop(&mut self) {
                let _ = self.0.remove_all();
            }
        }
        let naming = RunNaming::new(&format!("bo{}", std::process::id())).unwrap();
        let _ = naming.remove_all();
        let _cleanup = Cleanup(naming.clone());
        {
            let tx_bus = Bus::open(&naming, Role::Controller).unwrap();
            let rx_bus = Bus::open(&naming, Role::Aero).unwrap();
            let mut rx = rx_bus.inbox::<FlapCommand>(Stream::Flaps).unwrap();
            let mut tx = tx_bus.outbox::<FlapCommand>(Stream::Flaps).unwrap();
            tx.update_connections();
            let two = Limits { surface_count: Some(2), ..Limits::default() };
            rx.set_validation(OnInvalid::Drop, two);
            let send = |tx: &mut Outbox<FlapCommand>, step: u64, left: f64| {
                let mut m = FlapCommand { flap_count: 2, ..FlapCommand::default() };
                m.flaps_rad[0] = left;
                tx.send(&mut m, step, 0, 0).unwrap();
            };
            send(&mut tx, 0, 0.1); // seq 1
            assert!(rx.poll().unwrap());
            send(&mut tx, 1, 0.2); // seq 2
            assert!(rx.poll().unwrap());
            assert_eq!(rx.latest().unwrap().flaps_rad[0], 0.2);
            // seq 2 again (a replayed or reordered sample): counted, ignored, the newer one stays.
            tx.seq = 1;
            send(&mut tx, 0, 0.3);
            assert!(!rx.poll().unwrap());
            assert_eq!((rx.out_of_order, rx.latest().unwrap().flaps_rad[0]), (1, 0.2));
            // Out of range (100 deg) in real-time policy: dropped, counted, last valid kept.
            send(&mut tx, 3, 100f64.to_radians()); // seq 3
            assert!(!rx.poll().unwrap());
            assert_eq!((rx.rejected, rx.out_of_order), (1, 1));
            let (step, why) = rx.last_rejection.unwrap();
            assert_eq!((step, why.field, why.index), (3, "flaps_rad", Some(0)));
            assert_eq!(rx.latest().unwrap().flaps_rad[0], 0.2);
            // The refused seq 3 is not a gap: the next sample follows without a drop.
            send(&mut tx, 4, -0.4); // seq 4
            assert!(rx.poll().unwrap());
            assert_eq!((rx.dropped, rx.latest().unwrap().flaps_rad[0]), (0, -0.4));
            // A restarted producer begins at seq 1 again: taken.
            tx.seq = 0;
            send(&mut tx, 5, 0.5);
            assert!(rx.poll().unwrap());
            assert_eq!(rx.latest().unwrap().header.seq, 1);
            // A restarted producer is another publisher: a new sequence even when the consumer missed its seq 1
            // (here it starts at seq 3, below the 5 taken last): taken, counted as a restart, not as out of order.
            {
                let new_bus = Bus::open(&naming, Role::Controller).unwrap();
                let mut tx2 = new_bus.outbox::<FlapCommand>(Stream::Flaps).unwrap();
                tx2.update_connections();
                tx2.seq = 2;
                send(&mut tx2, 7, 0.7);
                assert!(rx.poll().unwrap());
                assert_eq!((rx.latest().unwrap().header.seq, rx.out_of_order, rx.producer_restarts), (3, 1, 1));
                assert_eq!(rx.latest().unwrap().flaps_rad[0], 0.7);
            }
            // Lockstep policy: the same bad sample is an error naming stream, field and value.
            rx.set_validation(OnInvalid::Fail, two);
            send(&mut tx, 6, f64::NAN);
            let e = rx.poll().unwrap_err().to_string();
            assert!(e.contains("nuri/flaps") && e.contains("flaps_rad[0] = NaN") && e.contains("step 6"), "{e}");
            // A stop message is not validated (its payload is empty).
            let mut stop = FlapCommand::default();
            tx.send(&mut stop, u64::MAX, 0, FLAG_STOP).unwrap();
            assert!(rx.poll().unwrap());
            assert!(rx.producer_stopped());
        }
    }
}
