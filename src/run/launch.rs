//! Starting, supervising and stopping the three service processes.
//!
//! The launcher finds the service binaries next to its own executable (building them with cargo when it was
//! started by `cargo run` and they are missing), starts each with the run's id, scenario and plan, and watches
//! them: in lockstep a child that ends early ends the run with an error naming it; in real time a dead service
//! is recorded and may be restarted by hand (see [`run`]); Ctrl-C or SIGTERM is passed on as SIGTERM;
//! anything still alive after a grace period is killed. Children also get SIGTERM if the launcher itself dies
//! (`PR_SET_PDEATHSIG`), so no process is left behind.

use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use nuri_protocol::bus::{Bus, Inbox, Stream};
use nuri_protocol::service::exit;
use nuri_protocol::{Mode, Role, RunNaming, Scenario, Schedule, Status, signals};

/// Where the service binaries are: `NURI_BIN_DIR`, else the folder of the running executable.
pub fn bin_dir() -> Result<PathBuf> {
    if let Some(d) = std::env::var_os("NURI_BIN_DIR") {
        return Ok(PathBuf::from(d));
    }
    let exe = std::env::current_exe().context("locating the nuri executable")?;
    Ok(exe.parent().map(Path::to_path_buf).unwrap_or_default())
}

/// The binaries of `roles`. When nuri was started by cargo (`cargo run`, `cargo test`: env `CARGO` is set),
/// cargo is asked to bring them up to date first, in nuri's own profile (it does not hold its lock while the
/// program runs): a missing binary is built, and a stale one, built from older library sources than this nuri,
/// cannot silently fly different physics. Otherwise they must be there.
pub fn find_binaries(roles: &[Role], quiet: bool) -> Result<Vec<PathBuf>> {
    let dir = bin_dir()?;
    let paths: Vec<PathBuf> = roles.iter().map(|r| dir.join(r.binary())).collect();
    let missing: Vec<String> = paths.iter().filter(|p| !p.is_file()).map(|p| p.display().to_string()).collect();
    let by_cargo = std::env::var_os("CARGO").filter(|_| std::env::var_os("NURI_BIN_DIR").is_none());
    let Some(cargo) = by_cargo else {
        if missing.is_empty() {
            warn_if_older(&paths, quiet);
            return Ok(paths);
        }
        bail!(
            "the service binaries are missing ({}); build them with \
             `cargo build --release -p aero-service -p dynamics-service -p controller-service --bins` \
             (same profile as nuri), or point NURI_BIN_DIR at them, or run with --in-process",
            missing.join(", ")
        );
    };
    // Same profile as the running nuri: target/<profile>/nuri.
    let profile = dir.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut cmd = Command::new(&cargo);
    cmd.arg("build");
    match profile.as_str() {
        "debug" => {}
        "release" => {
            cmd.arg("--release");
        }
        other => {
            cmd.args(["--profile", other]);
        }
    }
    cmd.args(["-p", "aero-service", "-p", "dynamics-service", "-p", "controller-service", "--bins"]);
    // Build from the workspace nuri was built from, wherever the user stands.
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
    if missing.is_empty() || quiet {
        cmd.arg("--quiet");
    } else {
        eprintln!("nuri: building the service binaries ({})", missing.join(", "));
    }
    let status = cmd.status().with_context(|| format!("running {}", Path::new(&cargo).display()))?;
    if !status.success() {
        bail!("building the service binaries failed ({status})");
    }
    if let Some(p) = paths.iter().find(|p| !p.is_file()) {
        bail!("cargo built the services, but {} is still missing", p.display());
    }
    Ok(paths)
}

/// Service binaries older than the library sources of the workspace nuri was built from were built from older
/// physics: the three-process run would then not be the in-process run. Say so. Compared with the sources, not
/// with nuri itself: cargo leaves an up-to-date service binary untouched when only the CLI is rebuilt. Without
/// that workspace (an installed nuri) there is nothing to compare with.
fn warn_if_older(paths: &[PathBuf], quiet: bool) {
    let mtime = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    // A service binary is named after its crate's folder and built from it, the protocol and the lock file.
    let sources = |name: &str| [name, "protocol", "Cargo.lock"].iter().filter_map(|d| newest_mtime(&root.join(d))).max();
    let old: Vec<String> = paths
        .iter()
        .filter_map(|p| p.file_name().map(|n| (p, n.to_string_lossy().into_owned())))
        .filter(|(p, name)| matches!((mtime(p), sources(name)), (Some(t), Some(s)) if t + Duration::from_secs(1) < s))
        .map(|(_, name)| name)
        .collect();
    if !old.is_empty() && !quiet {
        eprintln!(
            "nuri: warning: {} older than the library sources; rebuild them \
             (cargo build --release -p aero-service -p dynamics-service -p controller-service --bins)",
            old.join(", ")
        );
    }
}

/// The newest modification time of a file, or of the `.rs` and `Cargo.toml` files below a folder (`target`
/// and hidden folders skipped).
fn newest_mtime(path: &Path) -> Option<std::time::SystemTime> {
    let meta = std::fs::metadata(path).ok()?;
    if meta.is_file() {
        return meta.modified().ok();
    }
    let mut newest = None;
    for entry in std::fs::read_dir(path).ok()?.flatten() {
        let p = entry.path();
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let t = if p.is_dir() {
            if name.starts_with('.') || name == "target" { None } else { newest_mtime(&p) }
        } else if name.ends_with(".rs") || name == "Cargo.toml" {
            entry.metadata().and_then(|m| m.modified()).ok()
        } else {
            None
        };
        newest = newest.max(t);
    }
    newest
}

/// How one service process ended.
#[derive(Debug, Clone)]
pub struct ChildEnd {
    pub role: Role,
    pub status: Option<ExitStatus>,
    /// True if the launcher had to kill it.
    pub killed: bool,
}

impl ChildEnd {
    pub fn describe(&self) -> String {
        let bin = self.role.binary();
        match self.status {
            None if !self.killed => format!("{bin} (started by hand) is gone without its final status"),
            None => format!("{bin} did not end"),
            Some(s) => match (s.code(), s.signal()) {
                (Some(0), _) => format!("{bin} completed"),
                (Some(c), _) => format!("{bin} exited with code {c} ({})", exit_meaning(c)),
                (None, Some(sig)) => {
                    format!("{bin} was killed by {}{}", signals::signal_name(sig), if self.killed { " (by nuri)" } else { "" })
                }
                _ => format!("{bin} ended ({s})"),
            },
        }
    }

    pub fn ok(&self) -> bool {
        self.status.is_some_and(|s| s.success())
    }
}

fn exit_meaning(code: i32) -> &'static str {
    match code as u8 {
        exit::FAILED => "failed",
        exit::BAD_INPUT => "bad input",
        exit::STOPPED => "stopped by a signal",
        exit::PEER_ENDED => "a peer stopped or left",
        _ => "unexpected",
    }
}

/// A service that died during a real-time run while the others went on (`Supervision::departed`).
#[derive(Debug, Clone)]
pub struct Departure {
    pub end: ChildEnd,
    /// Seconds from the start of the run to the death (as the launcher reaped it).
    pub at_s: f64,
    /// Seconds from the death to the first heartbeat of a replacement started by hand, if one came.
    pub rejoined_after_s: Option<f64>,
}

/// What the supervision saw.
pub struct Supervision {
    /// How each process ended (a real-time service that died and was replaced is in `departed` instead).
    pub ends: Vec<ChildEnd>,
    /// Real-time mode: services that died while the run went on, and whether a replacement rejoined.
    pub departed: Vec<Departure>,
    /// The first service that ended abnormally while the others were running (the culprit).
    pub first_failure: Option<ChildEnd>,
    /// The launcher got Ctrl-C or SIGTERM.
    pub interrupted: Option<&'static str>,
    /// From the start of the first child to the end of the last.
    pub wall_time_s: f64,
}

/// Options of a three-process run.
pub struct Launch<'a> {
    pub scenario: &'a Path,
    pub plan: &'a Path,
    pub output: &'a Path,
    pub naming: &'a RunNaming,
    pub mode: Mode,
    pub speed: f64,
    pub join_timeout: f64,
    pub external: &'a [Role],
    pub quiet: bool,
    pub schedule: Schedule,
    /// Pin the services to CPUs: aero alone on the second CPU, dynamics and controller on the first (the
    /// lockstep chain dynamics -> aero -> dynamics then always crosses cores, and never waits on a migration).
    pub pin: bool,
}

/// The arguments a service is started with (also what a user types to restart it by hand in real-time mode).
fn service_args(role: Role, l: &Launch<'_>) -> Vec<std::ffi::OsString> {
    let mut a: Vec<std::ffi::OsString> = Vec::new();
    let mut push = |s: &dyn AsRef<std::ffi::OsStr>| a.push(s.as_ref().to_os_string());
    // Absolute paths: the same command works from any folder (a restart by hand).
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let (scenario, plan, output) = (abs(l.scenario), abs(l.plan), abs(l.output));
    push(&"--scenario");
    push(&scenario);
    push(&"--run-id");
    push(&l.naming.run_id());
    push(&"--plan");
    push(&plan);
    push(&"--stats");
    push(&l.naming.stats_file(role));
    push(&"--mode");
    push(&l.mode.name());
    push(&"--speed");
    push(&l.speed.to_string());
    push(&"--join-timeout");
    push(&l.join_timeout.to_string());
    if role == Role::Dynamics {
        push(&"--output");
        push(&output);
    }
    a
}

/// The restart command of a service as one shell line (with the run folder, if not the default).
pub fn restart_command(bin: &Path, role: Role, l: &Launch<'_>) -> String {
    let quote = |s: &std::ffi::OsStr| {
        let s = s.to_string_lossy();
        if s.chars().all(|c| c.is_ascii_alphanumeric() || "/._-=:,+".contains(c)) {
            s.into_owned()
        } else {
            format!("'{}'", s.replace('\'', "'\\''"))
        }
    };
    let mut line = String::new();
    if let Some(d) = std::env::var_os(nuri_protocol::naming::RUN_BASE_ENV) {
        line.push_str(&format!("{}={} ", nuri_protocol::naming::RUN_BASE_ENV, quote(&d)));
    }
    line.push_str(&quote(bin.as_os_str()));
    for a in service_args(role, l) {
        line.push(' ');
        line.push_str(&quote(&a));
    }
    line
}

fn spawn(bin: &Path, role: Role, l: &Launch<'_>) -> Result<Child> {
    let mut cmd = Command::new(bin);
    cmd.args(service_args(role, l));
    cmd.stdin(Stdio::null());
    if l.pin {
        let cpus = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
        let cpu = match role {
            Role::Aero => 1 % cpus,
            _ => 0,
        };
        cmd.env(nuri_protocol::service::CPU_ENV, cpu.to_string());
    }
    unsafe {
        cmd.pre_exec(|| {
            // If nuri dies, the child gets SIGTERM and stops cleanly.
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0);
            Ok(())
        });
    }
    cmd.spawn().with_context(|| format!("starting {}", bin.display()))
}

fn progress_bar(total: u64, quiet: bool) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
    if !quiet {
        pb.set_style(
            ProgressStyle::with_template("{spinner} simulated {msg} [{bar:40}] {percent:>3}% {elapsed} ({eta} left)")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
    }
    pb
}

/// Start the services (all but `external`), watch them, stop them; the run's namespace is removed at the end.
///
/// Lockstep: a service that ends abnormally ends the run (the others get SIGTERM). Real-time: a dead aero or
/// controller is recorded and the run goes on (the peers detect it and apply their fault policies); the command to
/// restart it is printed; a replacement started by hand that sends heartbeats rejoins. One not replaced within
/// `realtime.rejoin_timeout_s` ends the run with an error naming it. A dead dynamics is treated alike (its
/// replacement resumes from the last recorded state); not replaced, the peers end by themselves after the same
/// timeout and the launcher terminates what is left 2 s later.
pub fn run(l: &Launch<'_>) -> Result<Supervision> {
    let roles: Vec<Role> = Role::ALL.into_iter().filter(|r| !l.external.contains(r)).collect();
    let bins = find_binaries(&roles, l.quiet)?;
    let realtime = l.mode == Mode::Realtime;
    let rt = match Scenario::load(l.scenario) {
        Ok(s) => s.realtime,
        Err(_) => nuri_protocol::RealtimeConfig::default(),
    };
    std::fs::create_dir_all(l.naming.run_dir())
        .with_context(|| format!("creating {}", l.naming.run_dir().display()))?;
    std::fs::write(l.naming.run_dir().join("launcher.pid"), std::process::id().to_string())?;
    // The launcher watches every role's status: the dynamics' for the progress bar, all of them for rejoins and
    // for the final status of participants it did not start.
    let bus = Bus::open_named(l.naming, Role::Dynamics, "launcher")?;
    let mut status: Vec<Inbox<Status>> = Vec::new();
    for r in Role::ALL {
        status.push(bus.inbox::<Status>(Stream::Status(r))?);
    }
    let idx = |r: Role| r.id() as usize - 1;

    let start = Instant::now();
    let mut children: Vec<(Role, Child)> = Vec::new();
    for (role, bin) in roles.iter().zip(&bins) {
        match spawn(bin, *role, l) {
            Ok(c) => children.push((*role, c)),
            Err(e) => {
                stop_all(&mut children, Duration::from_secs(3));
                return Err(e);
            }
        }
    }
    if !l.external.is_empty() && !l.quiet {
        let ext: Vec<&str> = l.external.iter().map(|r| r.name()).collect();
        eprintln!(
            "nuri: waiting up to {} s for the external {} to join run {} (iceoryx2 prefix {}, root {}); \
             `nuri services {}` lists the services and message layouts",
            l.join_timeout,
            ext.join(", "),
            l.naming.run_id(),
            l.naming.prefix(),
            l.naming.iceoryx_root().display(),
            l.scenario.display()
        );
    }

    let pb = progress_bar(l.schedule.total_ticks, l.quiet);
    let mut shown = false;
    let mut ends: Vec<ChildEnd> = Vec::new();
    // (departure, when, status arrivals at the death, the replacement's pid once it rejoined)
    let mut departed: Vec<(Departure, Instant, u64, Option<i32>)> = Vec::new();
    let mut first_failure: Option<ChildEnd> = None;
    let mut interrupted = None;
    let mut terminate_sent: Option<Instant> = None;
    // A dead dynamics in real time: the peers get this long to detect it (and normally end by themselves).
    let mut terminate_at: Option<Instant> = None;
    let grace = Duration::from_secs(5);
    let rejoin_timeout = Duration::from_secs_f64(rt.rejoin_timeout_s);
    while !children.is_empty() {
        for inbox in status.iter_mut() {
            let _ = inbox.poll();
        }
        // Reap whoever ended.
        let mut i = 0;
        while i < children.len() {
            match children[i].1.try_wait() {
                Ok(Some(s)) => {
                    let (role, _) = children.remove(i);
                    let end = ChildEnd { role, status: Some(s), killed: false };
                    let abnormal = !s.success();
                    let running = interrupted.is_none() && terminate_sent.is_none() && terminate_at.is_none();
                    // Only a service of a run under way departs; one that fails at its start (bad input, no
                    // peers) ends the run as in lockstep.
                    let under_way = status[idx(Role::Dynamics)].latest().is_some_and(|d| d.header.step > 0);
                    let bad_input = s.code() == Some(exit::BAD_INPUT as i32);
                    if abnormal && realtime && running && under_way && !bad_input {
                        let bin = &bins[roles.iter().position(|r| *r == role).expect("started")];
                        let goes_on = if role == Role::Dynamics {
                            "aero and the controller hold their outputs; a restarted dynamics resumes from its last \
                             recorded state"
                        } else {
                            "the peers apply their fault policies"
                        };
                        eprintln!(
                            "nuri: {}; the real-time run goes on ({goes_on}); restart it within {} s with:\n  {}",
                            end.describe(),
                            rt.rejoin_timeout_s,
                            restart_command(bin, role, l)
                        );
                        let d = Departure { end, at_s: start.elapsed().as_secs_f64(), rejoined_after_s: None };
                        departed.push((d, Instant::now(), status[idx(role)].arrivals, None));
                        continue;
                    }
                    if abnormal && first_failure.is_none() && running {
                        first_failure = Some(end.clone());
                    }
                    ends.push(end);
                    if abnormal && terminate_sent.is_none() {
                        if realtime && role == Role::Dynamics && running {
                            terminate_at = Some(Instant::now() + Duration::from_secs(2));
                        } else if terminate_at.is_none() {
                            // The others would notice by themselves; telling them is faster and certain.
                            terminate(&children);
                            terminate_sent = Some(Instant::now());
                        }
                    }
                }
                Ok(None) => i += 1,
                Err(_) => i += 1,
            }
        }
        // Replacements: a heartbeat on the role's status stream after its death. A replacement is watched by its
        // pid (its pid file): if it dies in turn without its final status, it is a new departure.
        let mut again = Vec::new();
        for (d, since, arrivals, pid) in departed.iter_mut() {
            let role = d.end.role;
            let inbox = &status[idx(role)];
            if d.rejoined_after_s.is_none() && inbox.arrivals > *arrivals && !inbox.producer_stopped() {
                d.rejoined_after_s = Some(since.elapsed().as_secs_f64());
                *pid = std::fs::read_to_string(l.naming.run_dir().join(format!("nuri-{}.pid", role.name())))
                    .ok()
                    .and_then(|p| p.trim().parse::<i32>().ok());
                // Printed also with --quiet, like the death: it is what the user restarting it waits for.
                eprintln!("nuri: {} rejoined the run after {:.2} s", role.binary(), since.elapsed().as_secs_f64());
            } else if let Some(p) = *pid
                && !running(p)
                && !inbox.producer_stopped()
                && terminate_sent.is_none()
                && terminate_at.is_none()
            {
                *pid = None;
                let end = ChildEnd { role, status: None, killed: false };
                let bin = &bins[roles.iter().position(|r| *r == role).expect("started")];
                eprintln!(
                    "nuri: {}; restart it within {} s with:\n  {}",
                    end.describe(),
                    rt.rejoin_timeout_s,
                    restart_command(bin, role, l)
                );
                let d = Departure { end, at_s: start.elapsed().as_secs_f64(), rejoined_after_s: None };
                again.push((d, Instant::now(), inbox.arrivals, None));
            } else if d.rejoined_after_s.is_none()
                && since.elapsed() > rejoin_timeout
                && terminate_sent.is_none()
                && terminate_at.is_none()
            {
                eprintln!("nuri: {} was not restarted within {} s: ending the run", d.end.role.binary(), rt.rejoin_timeout_s);
                if first_failure.is_none() && interrupted.is_none() {
                    first_failure = Some(d.end.clone());
                }
                if role == Role::Dynamics {
                    // The peers wait as long and then end by themselves (`peer dynamics gone`), with their records.
                    terminate_at = Some(Instant::now() + Duration::from_secs(2));
                } else {
                    terminate(&children);
                    terminate_sent = Some(Instant::now());
                }
            }
        }
        departed.extend(again);
        if terminate_at.is_some_and(|t| Instant::now() >= t) && terminate_sent.is_none() {
            terminate(&children);
            terminate_sent = Some(Instant::now());
        }
        if signals::stop_requested() && interrupted.is_none() {
            interrupted = Some(nuri_protocol::wait::stop_reason());
            if terminate_sent.is_none() {
                terminate(&children);
                terminate_sent = Some(Instant::now());
            }
        }
        if let Some(t) = terminate_sent {
            if t.elapsed() > grace {
                for (role, mut c) in children.drain(..) {
                    let _ = c.kill();
                    let s = c.wait().ok();
                    ends.push(ChildEnd { role, status: s, killed: true });
                }
                break;
            }
        }
        if let Some(s) = status[idx(Role::Dynamics)].latest() {
            pb.set_position(s.header.step.min(l.schedule.total_ticks));
            pb.set_message(format!("{:.1} s", s.header.sim_time_ns as f64 / 1e9));
        }
        if !shown && !l.quiet && start.elapsed() > Duration::from_secs(1) {
            pb.set_draw_target(ProgressDrawTarget::stderr());
            shown = true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    if shown {
        pb.finish_and_clear();
    }
    // Participants the launcher did not start (external ones, replacements started by hand) write their
    // statistics when they end: wait for their final status, and for a replacement's process to exit.
    let others: Vec<Role> = Role::ALL
        .into_iter()
        .filter(|r| {
            l.external.contains(r) || departed.iter().any(|(d, ..)| d.end.role == *r && d.rejoined_after_s.is_some())
        })
        .collect();
    let t0 = Instant::now();
    let wait = if interrupted.is_some() { Duration::from_secs(1) } else { Duration::from_secs(3) };
    while t0.elapsed() < wait
        && others.iter().any(|r| status[idx(*r)].arrivals > 0 && !status[idx(*r)].producer_stopped())
    {
        for inbox in status.iter_mut() {
            let _ = inbox.poll();
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    for r in others.iter().filter(|r| !l.external.contains(r)) {
        let pid = std::fs::read_to_string(l.naming.run_dir().join(format!("nuri-{}.pid", r.name())))
            .ok()
            .and_then(|p| p.trim().parse::<i32>().ok());
        while let Some(p) = pid
            && running(p)
            && t0.elapsed() < wait + Duration::from_secs(2)
        {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    // A service that died and was never replaced fails the run, even if the dynamics reached its end.
    let mut departed: Vec<Departure> = departed.into_iter().map(|(d, ..)| d).collect();
    for d in departed.iter().filter(|d| d.rejoined_after_s.is_none()) {
        if first_failure.is_none() && interrupted.is_none() {
            first_failure = Some(d.end.clone());
        }
        ends.push(d.end.clone());
    }
    departed.retain(|d| d.rejoined_after_s.is_some());
    let wall_time_s = start.elapsed().as_secs_f64();
    drop(status);
    drop(bus);
    Ok(Supervision { ends, departed, first_failure, interrupted, wall_time_s })
}

/// Alive and not a zombie (a replacement started by someone else may wait to be reaped by its parent).
fn running(pid: i32) -> bool {
    nuri_protocol::bus::process_alive(pid)
        && std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .ok()
            .and_then(|s| s.rsplit_once(')').map(|(_, rest)| !rest.trim_start().starts_with('Z')))
            .unwrap_or(true)
}

fn terminate(children: &[(Role, Child)]) {
    for (_, c) in children {
        unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
    }
}

fn stop_all(children: &mut Vec<(Role, Child)>, grace: Duration) {
    terminate(children);
    let t0 = Instant::now();
    while t0.elapsed() < grace && children.iter_mut().any(|(_, c)| c.try_wait().ok().flatten().is_none()) {
        std::thread::sleep(Duration::from_millis(10));
    }
    for (_, c) in children.iter_mut() {
        let _ = c.kill();
        let _ = c.wait();
    }
    children.clear();
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{SystemTime, UNIX_EPOCH};

    #[test]
    fn newest_source_counts_rust_files_and_manifests_below_the_folder_only() {
        let dir = std::env::temp_dir().join(format!("nuri-newest-mtime-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let at = |rel: &str, secs: u64| {
            let p = dir.join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            let f = std::fs::File::create(&p).unwrap();
            f.set_modified(UNIX_EPOCH + Duration::from_secs(secs)).unwrap();
        };
        at("src/lib.rs", 1_000);
        at("Cargo.toml", 2_000);
        at("src/deep/mesh.rs", 3_000);
        at("target/release/build.rs", 9_000); // build output: skipped
        at(".git/x.rs", 9_000); // hidden: skipped
        at("notes.txt", 9_000); // not a source
        let newest = newest_mtime(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(newest, Some(UNIX_EPOCH + Duration::from_secs(3_000)));
        assert_eq!(newest_mtime(Path::new("/nonexistent/nuri")), None);
        assert!(newest_mtime(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.lock").as_path()).is_some_and(|t| t < SystemTime::now()));
    }
}
