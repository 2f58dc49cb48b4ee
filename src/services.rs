//! `nuri services SCENARIO`: what an outside participant must open to join a run of this scenario: the run's
//! iceoryx2 namespace, every service name with its message type, size, QoS, producer, consumer and rate, and the
//! byte layout of every message (the same facts as docs/protocol.md, from the code itself).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Result;
use nuri_protocol::bus::Stream;
use nuri_protocol::messages::HEADER_FIELDS;
use nuri_protocol::schema::FieldInfo;
use nuri_protocol::{FlapCommand, Forces, Message, Role, RunNaming, Scenario, State, Status};

/// Arguments of `nuri services`.
#[derive(clap::Args)]
pub struct Args {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Run id to show the namespace of (the one you will give `nuri run --run-id` and the services).
    #[arg(long, default_value = "default")]
    pub run_id: String,
    /// Also resolve the scenario (mass, inertia, initial state, surfaces) and write the run plan here, for
    /// starting the services by hand (`--plan FILE`).
    #[arg(long)]
    pub write_plan: Option<PathBuf>,
}

fn layout<M: Message>(out: &mut String) {
    let _ = writeln!(
        out,
        "  {} ({} bytes, align 8, schema hash {:#018x})",
        M::TYPE_NAME,
        core::mem::size_of::<M>(),
        M::SCHEMA_HASH
    );
    let _ = writeln!(out, "    {:>6} {:>4}  {:<18} {:<14} meaning", "offset", "size", "field", "type");
    let row = |out: &mut String, f: &FieldInfo, prefix: &str| {
        let _ = writeln!(out, "    {:>6} {:>4}  {:<18} {:<14} {}", f.offset, f.size, format!("{prefix}{}", f.name), f.ty, f.desc);
    };
    for f in HEADER_FIELDS {
        row(out, f, "header.");
    }
    for f in M::FIELDS {
        row(out, f, "");
    }
    let _ = writeln!(out, "    layout string: {}", M::LAYOUT);
}

pub fn run(args: Args) -> Result<i32> {
    let scenario = Scenario::load(&args.scenario)?;
    let naming = RunNaming::new(&args.run_id)?;
    let sched = scenario.schedule();
    let r = &scenario.rates;
    let model = aero::AeroModel::load(&scenario.wing, &aero::LoadOptions::default())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut o = String::new();
    let _ = writeln!(o, "Run namespace (run id {:?}):", naming.run_id());
    let _ = writeln!(o, "  iceoryx2 version    0.10.0 (exactly; other versions refuse to open the services)");
    let _ = writeln!(o, "  config.global.prefix     {}", naming.prefix());
    let _ = writeln!(o, "  config.global.root_path  {}/", naming.iceoryx_root().display());
    let _ = writeln!(o, "  node signal handling: disabled (handle SIGINT/SIGTERM yourself, then send a stop message)");
    let _ = writeln!(o);
    let _ = writeln!(o, "Time: mode {}, dynamics tick {} ns ({} Hz), {} ticks (0 ..= {}), {} s", scenario.mode.name(), sched.dt_ns, r.dynamics_hz, sched.total_ticks, sched.total_ticks, scenario.duration_s);
    let _ = writeln!(o, "  aero every {} ticks ({} Hz), controller every {} ticks ({} Hz), trajectory row every {} ticks ({} Hz)", sched.aero_every, r.aero_hz, sched.controller_every, r.controller_hz, sched.output_every, r.output_hz);
    let _ = writeln!(o, "Control surfaces (flap index order): {}", model.surfaces().iter().enumerate().map(|(i, s)| format!("{i}={s}")).collect::<Vec<_>>().join(", "));
    let _ = writeln!(o);
    let _ = writeln!(o, "Publish-subscribe services (history 1, subscriber buffer 1, safe overflow on, max 2 publishers, max 4 subscribers, max 8 nodes, no user header):");
    for s in [Stream::StateToAero, Stream::StateToController, Stream::Forces, Stream::Flaps] {
        let (rate, when) = match s {
            Stream::StateToAero | Stream::Forces => (r.aero_hz, format!("ticks k % {} == 0", sched.aero_every)),
            _ => (r.controller_hz, format!("ticks k % {} == 0", sched.controller_every)),
        };
        let _ = writeln!(o, "  {:<24} {:<22} {} -> {}, {} Hz ({when})", s.service_name(), s.type_name(), s.producer(), s.consumer().map(|c| c.name()).unwrap_or("-"), rate);
    }
    for role in Role::ALL {
        let _ = writeln!(o, "  {:<24} {:<22} {role} -> launcher, 10 per simulated second", RunNaming::status_topic(role), Status::TYPE_NAME);
    }
    let _ = writeln!(o, "Wake-ups (lockstep): event service nuri/wake/<role> (the role listens, producers notify); optional one-entry blackboard nuri/sleeping/<role> (key u64 0, value u64: the step the role sleeps for, 0 awake), created by the role before its listener; without it the role is notified after every message.");
    let _ = writeln!(o);
    let _ = writeln!(o, "Message layouts (little-endian, #[repr(C)], no padding):");
    layout::<State>(&mut o);
    layout::<Forces>(&mut o);
    layout::<FlapCommand>(&mut o);
    layout::<Status>(&mut o);
    print!("{o}");
    if let Some(path) = &args.write_plan {
        let plan = crate::run::plan::resolve(&scenario, &scenario.output_dir())?;
        plan.write(path)?;
        eprintln!("run plan written to {}", path.display());
    }
    Ok(0)
}
