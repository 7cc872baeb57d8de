//! Per-frame claims, so that several writers can share one output folder (array tasks on a
//! shared file system, a `--resume` started beside a running render) without rendering a frame
//! twice at once or deleting each other's files, and a killed writer never leaves a frame stuck.
//!
//! A claim is the file `.regolith/claims/NNNNNN`, made with an exclusive create (O_EXCL, atomic
//! on local file systems and on NFS v3/v4, unlike `flock`, which NFS emulates with byte-range
//! locks that some servers do not keep), holding its owner: host, boot id, pid and the start
//! time of that process. While it renders, the owner renews the claim (its mtime) every
//! sixth of the lease. Another writer takes a claim over when its owner is known to be dead
//! (same host and boot, and no process with that pid and start time: a SIGKILLed task is taken
//! over at once) or when the claim has not been renewed for a whole lease (a task on another
//! node or in another container; this needs the nodes' clocks within a fraction of the lease,
//! as NTP keeps them). Take-over renames the stale claim aside first, so of two writers that
//! judged it stale only one wins.
//!
//! Claims only prevent duplicate work: every frame's bytes are a pure function of the scenario,
//! each writer stages its files under names of its own ([`Owner::tag`]) and renames them into
//! place, so even two writers that both believe they own a frame write the same bytes.

use std::fs;
use std::io::{ErrorKind, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime};

use serde::{Deserialize, Serialize};

use super::frame_writer::STATE_DIR;
use crate::error::{Error, Result};

/// Default lease: a claim not renewed for this long is stale.
pub const DEFAULT_LEASE: Duration = Duration::from_secs(60);
/// The variable that changes the lease, in seconds.
pub const LEASE_VAR: &str = "REGOLITH_CLAIM_LEASE_S";

/// The lease in force: [`LEASE_VAR`] if set (seconds, at least 1), else [`DEFAULT_LEASE`].
pub fn lease_from_env() -> Result<Duration> {
    match std::env::var(LEASE_VAR) {
        Err(_) => Ok(DEFAULT_LEASE),
        Ok(text) => match text.trim().parse::<f64>() {
            Ok(s) if s.is_finite() && s >= 1.0 => Ok(Duration::from_secs_f64(s)),
            _ => Err(Error::input(LEASE_VAR, format!("`{text}`: expected a number of seconds, at least 1"))),
        },
    }
}

/// A writing process, as other writers see it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Owner {
    pub host: String,
    /// The kernel's boot id: tells a rebooted node (or another node of the same name) apart.
    pub boot_id: String,
    pub pid: u32,
    /// Start time of the process, clock ticks after boot (Linux): tells a reused pid apart.
    pub start_ticks: u64,
}

/// What this process can tell about another writer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Liveness {
    Alive,
    Dead,
    /// On another host (or boot): only the lease tells.
    Unknown,
}

impl Owner {
    /// This process.
    pub fn me() -> &'static Owner {
        static ME: OnceLock<Owner> = OnceLock::new();
        ME.get_or_init(|| {
            let pid = std::process::id();
            Owner { host: hostname(), boot_id: boot_id(), pid, start_ticks: start_ticks(pid).unwrap_or(0) }
        })
    }

    /// Short key of the host and boot.
    fn host_key(&self) -> String {
        crate::hash::sha256_hex(format!("{}\n{}", self.host, self.boot_id).as_bytes())[..8].to_string()
    }

    /// A name part unique to this process among all writers of a folder:
    /// `<host key>-<pid>-<start ticks>`; staged files carry it.
    pub fn tag(&self) -> String {
        format!("{}-{}-{}", self.host_key(), self.pid, self.start_ticks)
    }

    /// Whether this writer still runs, as far as this process can see.
    pub fn liveness(&self) -> Liveness {
        let me = Owner::me();
        if self.host != me.host || self.boot_id != me.boot_id {
            return Liveness::Unknown;
        }
        process_liveness(self.pid, self.start_ticks)
    }

    /// The liveness of the writer that staged a file with this [`Owner::tag`].
    pub fn liveness_of_tag(tag: &str) -> Liveness {
        let mut parts = tag.splitn(3, '-');
        let (Some(key), Some(pid), Some(start)) = (parts.next(), parts.next(), parts.next()) else {
            return Liveness::Unknown;
        };
        match (key == Owner::me().host_key(), pid.parse(), start.parse()) {
            (true, Ok(pid), Ok(start)) => process_liveness(pid, start),
            _ => Liveness::Unknown,
        }
    }
}

impl std::fmt::Display for Owner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "pid {} on {}", self.pid, self.host)
    }
}

fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is ours and its length is passed; gethostname NUL-terminates within it.
    let r = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    if r == 0 && end > 0 { String::from_utf8_lossy(&buf[..end]).into_owned() } else { "unknown-host".into() }
}

fn boot_id() -> String {
    fs::read_to_string("/proc/sys/kernel/random/boot_id").map(|s| s.trim().to_string()).unwrap_or_default()
}

/// Field 22 of /proc/PID/stat (after the parenthesised command name, which may hold spaces).
fn start_ticks(pid: u32) -> Option<u64> {
    let stat = fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    stat.rsplit_once(')')?.1.split_whitespace().nth(19)?.parse().ok()
}

fn process_liveness(pid: u32, start: u64) -> Liveness {
    if Path::new("/proc/self/stat").exists() {
        return match start_ticks(pid) {
            Some(s) if s == start => Liveness::Alive,
            _ => Liveness::Dead,
        };
    }
    // Without /proc: a signal-0 probe (a reused pid then reads as alive, and the lease decides).
    // SAFETY: kill with signal 0 only checks that the process exists.
    let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
    if r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM) {
        Liveness::Alive
    } else {
        Liveness::Dead
    }
}

/// The claims folder of an output folder.
pub fn claims_dir(out: &Path) -> PathBuf {
    out.join(STATE_DIR).join("claims")
}

fn claim_path(out: &Path, frame: u64) -> PathBuf {
    claims_dir(out).join(format!("{frame:06}"))
}

/// A claim as found on disk.
#[derive(Debug, Clone)]
pub struct Found {
    pub frame: u64,
    /// None while its creator is between the create and the write (or if it is damaged).
    pub owner: Option<Owner>,
    /// Time since the last renewal, by this machine's clock.
    pub age: Duration,
    bytes: Vec<u8>,
}

impl Found {
    /// Stale: the owner is dead, or the lease ran out.
    pub fn is_stale(&self, lease: Duration) -> bool {
        self.owner.as_ref().is_some_and(|o| o.liveness() == Liveness::Dead) || self.age > lease
    }
}

/// Reads a claim (opening it revalidates NFS's cached attributes, so the mtime is current).
fn read_claim(path: &Path, frame: u64) -> std::io::Result<Found> {
    let mut f = fs::File::open(path)?;
    let modified = f.metadata()?.modified()?;
    let mut bytes = Vec::new();
    f.read_to_end(&mut bytes)?;
    let owner = serde_json::from_slice(&bytes).ok();
    let age = SystemTime::now().duration_since(modified).unwrap_or_default();
    Ok(Found { frame, owner, age, bytes })
}

/// Every claim in a folder, by frame.
pub fn all_claims(out: &Path) -> Vec<Found> {
    let Ok(entries) = fs::read_dir(claims_dir(out)) else { return Vec::new() };
    let mut found: Vec<Found> = entries
        .flatten()
        .filter_map(|e| {
            let frame = e.file_name().to_str()?.parse().ok()?;
            read_claim(&e.path(), frame).ok()
        })
        .collect();
    found.sort_by_key(|c| c.frame);
    found
}

/// The outcome of [`try_claim`].
pub enum Attempt {
    /// This process now owns the frame until the claim is dropped.
    Owned(Claim),
    /// A live writer owns it.
    Busy(Option<Owner>),
}

/// Claims `frame` in `out` for this process, taking over a stale claim.
pub fn try_claim(out: &Path, frame: u64, lease: Duration) -> Result<Attempt> {
    let dir = claims_dir(out);
    fs::create_dir_all(&dir).map_err(|e| Error::write(&dir, e))?;
    let path = claim_path(out, frame);
    let mut own = serde_json::to_vec(Owner::me()).expect("owner serialises");
    own.push(b'\n');
    // A few rounds: each lost race (a claim that vanished or was taken over under us) retries.
    for _ in 0..8 {
        match fs::OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(mut f) => {
                f.write_all(&own).and_then(|_| f.sync_all()).map_err(|e| Error::write(&path, e))?;
                return Ok(Attempt::Owned(Claim::start(path, own, lease)));
            }
            Err(e) if e.kind() == ErrorKind::AlreadyExists => {}
            Err(e) if e.kind() == ErrorKind::NotFound => {
                // The empty claims folder was removed by a writer that finished: make it again.
                fs::create_dir_all(&dir).map_err(|e| Error::write(&dir, e))?;
                continue;
            }
            Err(e) => return Err(Error::write(&path, e)),
        }
        let found = match read_claim(&path, frame) {
            Ok(f) => f,
            Err(e) if e.kind() == ErrorKind::NotFound => continue,
            Err(e) => return Err(Error::other(format!("{}: cannot read: {e}", path.display()))),
        };
        if found.bytes == own {
            // Ours from an earlier attempt in this process (cannot normally happen): keep it.
            return Ok(Attempt::Owned(Claim::start(path, own, lease)));
        }
        if !found.is_stale(lease) {
            return Ok(Attempt::Busy(found.owner));
        }
        // Take over: move the stale claim aside; only one of several takers gets it.
        let aside = dir.join(format!(".{frame:06}.{}.stale", Owner::me().tag()));
        match fs::rename(&path, &aside) {
            Ok(()) => {}
            Err(e) if e.kind() == ErrorKind::NotFound => continue,
            Err(e) => return Err(Error::write(&path, e)),
        }
        let moved = fs::read(&aside).unwrap_or_default();
        if moved != found.bytes {
            // A fresh claim was made between our look and the rename: put it back.
            let _ = fs::hard_link(&aside, &path);
            let _ = fs::remove_file(&aside);
            return Ok(Attempt::Busy(serde_json::from_slice(&moved).ok()));
        }
        let _ = fs::remove_file(&aside);
    }
    Ok(Attempt::Busy(None))
}

/// A frame this process owns; renewed while it lives, released when dropped.
pub struct Claim {
    path: PathBuf,
    own: Vec<u8>,
    stop: Option<mpsc::Sender<()>>,
    renewer: Option<JoinHandle<()>>,
}

impl Claim {
    fn start(path: PathBuf, own: Vec<u8>, lease: Duration) -> Claim {
        let (tx, rx) = mpsc::channel::<()>();
        let (p, o) = (path.clone(), own.clone());
        let renewer = std::thread::Builder::new()
            .name("regolith-claim".into())
            .spawn(move || {
                // recv_timeout returns Err(Timeout) each period; a message or a hang-up ends it.
                while let Err(mpsc::RecvTimeoutError::Timeout) = rx.recv_timeout(lease / 6) {
                    if !renew(&p, &o) {
                        break;
                    }
                }
            })
            .ok();
        Claim { path, own, stop: Some(tx), renewer }
    }
}

/// Touches the claim if it is still ours; false when it is not (taken over) or is gone.
fn renew(path: &Path, own: &[u8]) -> bool {
    let Ok(mut f) = fs::OpenOptions::new().read(true).write(true).open(path) else { return false };
    let mut bytes = Vec::new();
    if f.read_to_end(&mut bytes).is_err() || bytes != own {
        return false;
    }
    f.set_modified(SystemTime::now()).is_ok()
}

impl Drop for Claim {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(t) = self.renewer.take() {
            let _ = t.join();
        }
        if fs::read(&self.path).is_ok_and(|b| b == self.own) {
            let _ = fs::remove_file(&self.path);
        }
    }
}

/// Removes the stale claims of frames that `finished` says are done (a writer killed after its
/// frame's record was written but before it released the claim), stale take-over leftovers, and
/// the claims folder itself once it is empty (a writer about to claim makes it again).
pub fn sweep(out: &Path, lease: Duration, finished: impl Fn(u64) -> bool) {
    for c in all_claims(out) {
        if c.is_stale(lease) && finished(c.frame) {
            let _ = fs::remove_file(claim_path(out, c.frame));
        }
    }
    let Ok(entries) = fs::read_dir(claims_dir(out)) else { return };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let old = e.metadata().and_then(|m| m.modified()).is_ok_and(|t| t.elapsed().unwrap_or_default() > lease);
        if name.starts_with('.') && name.ends_with(".stale") && old {
            let _ = fs::remove_file(e.path());
        }
    }
    let _ = fs::remove_dir(claims_dir(out));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("regolith-claim-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    fn write_claim(out: &Path, frame: u64, owner: &Owner, age: Duration) {
        let p = claim_path(out, frame);
        fs::create_dir_all(p.parent().unwrap()).unwrap();
        fs::write(&p, serde_json::to_vec(owner).unwrap()).unwrap();
        let f = fs::File::options().write(true).open(&p).unwrap();
        f.set_modified(SystemTime::now() - age).unwrap();
    }

    #[test]
    fn this_process_is_alive_and_an_exited_child_is_dead() {
        let me = Owner::me();
        assert!(me.pid > 0 && !me.host.is_empty());
        assert_eq!(me.liveness(), Liveness::Alive);
        assert_eq!(Owner::liveness_of_tag(&me.tag()), Liveness::Alive);
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        let start = start_ticks(pid);
        child.wait().unwrap();
        let gone = Owner { pid, start_ticks: start.unwrap_or(1), ..me.clone() };
        assert_eq!(gone.liveness(), Liveness::Dead);
        // Same pid, another start time: a reused pid is not the owner.
        assert_eq!(Owner { start_ticks: me.start_ticks + 1, ..me.clone() }.liveness(), Liveness::Dead);
        assert_eq!(Owner { host: "elsewhere".into(), ..gone }.liveness(), Liveness::Unknown);
    }

    #[test]
    fn a_claim_excludes_others_until_dropped_and_stale_claims_are_taken_over() {
        let out = scratch("excl");
        let lease = Duration::from_secs(30);
        let Attempt::Owned(c) = try_claim(&out, 3, lease).unwrap() else { panic!("first claim") };
        assert!(claim_path(&out, 3).exists());
        // A live owner elsewhere with a fresh lease: busy.
        let other = Owner { host: "node-b".into(), boot_id: "b".into(), pid: 42, start_ticks: 7 };
        write_claim(&out, 4, &other, Duration::from_secs(5));
        assert!(matches!(try_claim(&out, 4, lease).unwrap(), Attempt::Busy(Some(o)) if o == other));
        // The same owner after its lease ran out: taken over.
        write_claim(&out, 4, &other, Duration::from_secs(31));
        let Attempt::Owned(c4) = try_claim(&out, 4, lease).unwrap() else { panic!("stale lease not taken over") };
        // A dead owner on this host: taken over at once, however fresh its lease.
        let dead = Owner { start_ticks: Owner::me().start_ticks + 1, ..Owner::me().clone() };
        write_claim(&out, 5, &dead, Duration::ZERO);
        let Attempt::Owned(c5) = try_claim(&out, 5, lease).unwrap() else { panic!("dead owner not taken over") };
        drop((c, c4, c5));
        assert!(all_claims(&out).is_empty(), "released claims are removed");
        // An empty claim (its maker between create and write) is live within the lease.
        fs::write(claim_path(&out, 6), b"").unwrap();
        assert!(matches!(try_claim(&out, 6, lease).unwrap(), Attempt::Busy(None)));
        let _ = fs::remove_dir_all(&out);
    }

    #[test]
    fn a_held_claim_is_renewed() {
        let out = scratch("renew");
        let lease = Duration::from_millis(600);
        let Attempt::Owned(c) = try_claim(&out, 1, lease).unwrap() else { panic!() };
        std::thread::sleep(Duration::from_millis(1500));
        let found = &all_claims(&out)[0];
        assert!(found.age < lease, "renewed within the lease: age {:?}", found.age);
        assert!(!found.is_stale(lease));
        drop(c);
        let _ = fs::remove_dir_all(&out);
    }

    #[test]
    fn sweep_removes_stale_claims_of_finished_frames_only() {
        let out = scratch("sweep");
        let dead = Owner { start_ticks: Owner::me().start_ticks + 1, ..Owner::me().clone() };
        let other = Owner { host: "node-b".into(), boot_id: "b".into(), pid: 42, start_ticks: 7 };
        write_claim(&out, 1, &dead, Duration::ZERO);
        write_claim(&out, 2, &dead, Duration::ZERO);
        write_claim(&out, 3, &other, Duration::ZERO);
        sweep(&out, DEFAULT_LEASE, |f| f != 2);
        let left: Vec<u64> = all_claims(&out).iter().map(|c| c.frame).collect();
        assert_eq!(left, vec![2, 3], "frame 1 swept; 2 unfinished; 3 live elsewhere");
        let _ = fs::remove_dir_all(&out);
    }
}
