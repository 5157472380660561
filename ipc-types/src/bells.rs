//! The run's doorbells: how the writer of a message wakes its reader, at the cost of
//! one futex wake-up (issue 37).
//!
//! Each reader of the loop — the controllers, the supervisor, the plant — has a bell:
//! a sequence word and a count of sleepers, a cache line of one shared page,
//! `/dev/shm/edrm-bells.<uid>.<run id>`. A writer publishes its sample, then rings
//! ([`Bell::ring`]): it increments the sequence, and only if a reader sleeps, wakes it
//! (`FUTEX_WAKE`; a reader that spins or works costs the writer no system call). A
//! reader ([`Bell::sleep_until`]) counts itself a sleeper, reads the sequence, checks
//! its data and, if there is none, sleeps on the sequence word with an absolute
//! deadline (`FUTEX_WAIT_BITSET`, an hrtimer). Either the writer sees the sleeper (and
//! wakes it, and the kernel's compare-and-queue makes a wake-up before the sleep end it
//! at once), or the reader's read of the sequence comes after the ring, and so does its
//! check of the data: no wake-up is lost, no wait outlives its deadline.
//!
//! This replaces iceoryx2's event, a unix datagram socket: its notify is a `sendto` per
//! listener and its wait a `ppoll` and one or two `recvfrom`; measured at 10 kHz, the
//! socket path was most of the kernel's share of a period (BENCHMARKS, "Rates above
//! 1 kHz").
//!
//! The page's life: every process of the run opens it ([`Bells::open`]; the first one
//! creates it) and holds a shared `flock` on it while it has it mapped; the last one to
//! leave (the one that can take the lock exclusively) removes the file, so a clean exit
//! leaves nothing in /dev/shm. A crashed process's lock goes with it, so the supervisor's
//! start ([`Bells::fresh`]) removes the pages of runs nobody holds any more. The layout
//! (64-byte lines in [`Wake`] order: `u32` sequence, `u32` sleepers) is the contract the
//! Python SDK (`edrm.bells`) implements too.

use crate::services::IpcError;
use std::fs::{File, OpenOptions, TryLockError};
use std::os::unix::fs::{MetadataExt as _, OpenOptionsExt as _};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

/// Which process a bell wakes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// The controllers, when a state was published.
    Controllers,
    /// The supervisor, when a state or a command was published.
    Supervisor,
    /// The plant, when a plant command was published.
    Plant,
}

impl Wake {
    /// The bell's line in the page (the layout's contract).
    pub const fn index(self) -> usize {
        match self {
            Wake::Controllers => 0,
            Wake::Supervisor => 1,
            Wake::Plant => 2,
        }
    }
}

/// Bytes between two bells: one cache line each, so a ring of one does not take the
/// line another is read from.
pub const BELL_STRIDE: usize = 64;
/// The page's length [bytes].
pub const PAGE_LEN: usize = 4096;
/// Where the pages live, and how their names start.
const DIR: &str = "/dev/shm";
const PREFIX: &str = "edrm-bells.";
/// How long an open retries while another process creates or removes the page.
const OPEN_TRIES: u32 = 200;

/// One bell: a sequence word the readers sleep on, and how many sleep.
#[repr(C, align(64))]
pub struct Bell {
    seq: AtomicU32,
    sleepers: AtomicU32,
}

const _: () = assert!(std::mem::size_of::<Bell>() == BELL_STRIDE);
const _: () = assert!(3 * BELL_STRIDE <= PAGE_LEN);

impl Bell {
    /// Tells the reader that new data is there: called after the data is published.
    /// A system call only if the reader sleeps.
    pub fn ring(&self) {
        self.seq.fetch_add(1, Ordering::SeqCst);
        if self.sleepers.load(Ordering::SeqCst) != 0 {
            edrm_os::futex::wake_all(&self.seq);
        }
    }

    /// Sleeps until this bell rings, `until_ns` (absolute `CLOCK_MONOTONIC`) passes, or
    /// a signal arrives, unless `ready()` already holds (checked after the sleeper is
    /// counted, so a ring after the check always ends the sleep). It may return early
    /// (a ring whose data the caller already took), so callers re-check.
    pub fn sleep_until(&self, ready: impl Fn() -> bool, until_ns: u64) {
        self.sleepers.fetch_add(1, Ordering::SeqCst);
        let seen = self.seq.load(Ordering::SeqCst);
        if !ready() {
            edrm_os::futex::wait_until(&self.seq, seen, until_ns);
        }
        self.sleepers.fetch_sub(1, Ordering::SeqCst);
    }

    /// The sequence word itself (the wake floor's ping-pong sleeps on it).
    pub(crate) fn word(&self) -> &AtomicU32 {
        &self.seq
    }

    /// How many times the bell has rung (wrapping).
    pub fn rings(&self) -> u32 {
        self.seq.load(Ordering::SeqCst)
    }
}

/// The run's page of bells, mapped; removed by the last process of the run to drop it.
pub struct Bells {
    /// PAGE_LEN bytes of the file, shared, read-write; unmapped when dropped
    page: memmap2::MmapRaw,
    file: File,
    path: PathBuf,
}

/// How this user's pages' names start.
fn user_prefix() -> String {
    format!("{PREFIX}{}.", edrm_os::host::uid())
}

/// The page of run `run_id` for this user.
pub fn page_path(run_id: &str) -> PathBuf {
    Path::new(DIR).join(format!("{}{run_id}", user_prefix()))
}

fn io_err(what: String, e: std::io::Error) -> IpcError {
    IpcError {
        what,
        detail: e.to_string(),
    }
}

impl Bells {
    /// Opens (or creates) the bells of run `run_id`.
    pub fn open(run_id: &str) -> Result<Bells, IpcError> {
        let path = page_path(run_id);
        let what = || format!("opening the run's doorbells {}", path.display());
        for _ in 0..OPEN_TRIES {
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .mode(0o600)
                .open(&path)
                .map_err(|e| io_err(what(), e))?;
            match file.try_lock_shared() {
                Ok(()) => {}
                // The last process of a run is removing it: open the next one.
                Err(TryLockError::WouldBlock) => {
                    std::thread::sleep(std::time::Duration::from_millis(1));
                    continue;
                }
                Err(TryLockError::Error(e)) => return Err(io_err(what(), e)),
            }
            // The file locked may have been removed between the open and the lock.
            let held = file.metadata().map_err(|e| io_err(what(), e))?;
            match std::fs::metadata(&path) {
                Ok(m) if m.ino() == held.ino() && m.dev() == held.dev() => {}
                _ => continue,
            }
            if held.len() < PAGE_LEN as u64 {
                file.set_len(PAGE_LEN as u64)
                    .map_err(|e| io_err(what(), e))?;
            }
            // A shared read-write mapping of PAGE_LEN bytes of a file at least that long
            // (set above; it never shrinks while a lock is held: only the last holder
            // removes it, and nothing truncates it).
            let page = memmap2::MmapOptions::new()
                .len(PAGE_LEN)
                .map_raw(&file)
                .map_err(|e| io_err(what(), e))?;
            return Ok(Bells { page, file, path });
        }
        Err(IpcError {
            what: what(),
            detail: format!(
                "another process kept creating or removing it for {OPEN_TRIES} tries; is a \
                 stack of this run id starting or ending? Retry, or pick another --run-id"
            ),
        })
    }

    /// The bells of a run that starts now (the supervisor's, the bench's): the page a
    /// crashed run of this id left is replaced, and the pages of runs whose processes
    /// are all gone are removed. Says how many were removed.
    pub fn fresh(run_id: &str) -> Result<(Bells, usize), IpcError> {
        let removed = remove_dead();
        let path = page_path(run_id);
        // A page of this id still held belongs to processes of a crashed run (the
        // supervisor's own services refuse a second live supervisor before this): they
        // keep their page, the new run gets a page of its own.
        let _ = std::fs::remove_file(&path);
        Ok((Bells::open(run_id)?, removed))
    }

    /// The bell that wakes `who`.
    pub fn bell(&self, who: Wake) -> &Bell {
        // SAFETY: the mapping holds PAGE_LEN bytes, aligned to a page, and lives as long
        // as `self`; the index is below 3, so the bell lies inside it; it is
        // zero-initialised (a valid Bell) by the file's creation and only reached through
        // atomics, so processes sharing it never make a data race.
        unsafe { &*self.page.as_ptr().cast::<Bell>().add(who.index()) }
    }

    /// Rings `who`'s bell.
    pub fn ring(&self, who: Wake) {
        self.bell(who).ring();
    }

    /// The page's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for Bells {
    fn drop(&mut self) {
        // The last holder can take the lock exclusively: it removes the page, if the
        // path still names it.
        if self.file.try_lock().is_ok() {
            if let (Ok(held), Ok(now)) = (self.file.metadata(), std::fs::metadata(&self.path)) {
                if held.ino() == now.ino() && held.dev() == now.dev() {
                    let _ = std::fs::remove_file(&self.path);
                }
            }
        }
    }
}

/// Removes this user's pages that no process holds (left by crashed runs); returns how
/// many.
pub fn remove_dead() -> usize {
    let mine = user_prefix();
    let Ok(dir) = std::fs::read_dir(DIR) else {
        return 0;
    };
    let mut removed = 0;
    for entry in dir.flatten() {
        let name = entry.file_name();
        if !name.to_string_lossy().starts_with(&mine) {
            continue;
        }
        let Ok(file) = File::open(entry.path()) else {
            continue;
        };
        if file.try_lock().is_ok() && std::fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// The page run `run_id` left behind, if any (a clean exit leaves none).
pub fn leftover(run_id: &str) -> Option<PathBuf> {
    let p = page_path(run_id);
    p.exists().then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use edrm_os::clock::now_ns;

    fn run(tag: &str) -> String {
        format!("bells-{tag}-{}", std::process::id())
    }

    #[test]
    fn the_last_holder_removes_the_page_and_a_dead_page_is_removed_at_start() {
        let id = run("life");
        let a = Bells::open(&id).expect("open");
        let b = Bells::open(&id).expect("open again");
        assert_eq!(a.path(), b.path());
        a.ring(Wake::Plant);
        assert_eq!(b.bell(Wake::Plant).rings(), 1, "both map one page");
        drop(a);
        assert!(leftover(&id).is_some(), "removed while a holder remains");
        drop(b);
        assert!(
            leftover(&id).is_none(),
            "the last holder left the page behind"
        );
        // A page no process holds (a crashed run's) is removed by the next start.
        let dead = run("dead");
        std::fs::write(page_path(&dead), [0u8; 16]).expect("a dead run's page");
        let (fresh, _) = Bells::fresh(&run("fresh")).expect("fresh");
        assert!(
            leftover(&dead).is_none(),
            "a dead run's page survived a start"
        );
        drop(fresh);
    }

    #[test]
    fn a_ring_ends_a_sleep_and_a_sleep_without_one_ends_at_its_deadline() {
        let id = run("ring");
        let bells = std::sync::Arc::new(Bells::open(&id).expect("open"));
        // Unrung: the sleep ends by its deadline (bounded: 2 ms here).
        let until = now_ns() + 2_000_000;
        bells.bell(Wake::Supervisor).sleep_until(|| false, until);
        assert!(
            now_ns() >= until,
            "a sleep ended before its deadline unrung"
        );
        // Ready data: no sleep at all, whatever the deadline.
        let t = now_ns();
        bells
            .bell(Wake::Supervisor)
            .sleep_until(|| true, now_ns() + 10_000_000_000);
        assert!(now_ns() - t < 1_000_000_000);
        // Rung from another thread while asleep: every one of 200 rings ends its
        // sleep, long before the 10 s deadline (a lost wake-up would take 10 s; the
        // whole test's bound is "no sleep reached its deadline"). The ringer rings
        // ring i only once the sleeper has seen ring i − 1 (`seen`).
        let flag = std::sync::Arc::new(AtomicU32::new(0));
        let seen = std::sync::Arc::new(AtomicU32::new(0));
        let (b2, f2, s2) = (bells.clone(), flag.clone(), seen.clone());
        let ringer = std::thread::spawn(move || {
            for i in 1..=200u32 {
                while s2.load(Ordering::SeqCst) != i - 1 {
                    std::hint::spin_loop();
                }
                std::thread::sleep(std::time::Duration::from_micros(50));
                f2.store(i, Ordering::SeqCst);
                b2.ring(Wake::Supervisor);
            }
        });
        for i in 1..=200u32 {
            let deadline = now_ns() + 10_000_000_000;
            while flag.load(Ordering::SeqCst) != i {
                bells
                    .bell(Wake::Supervisor)
                    .sleep_until(|| flag.load(Ordering::SeqCst) == i, deadline);
                assert!(now_ns() < deadline, "ring {i} was lost");
            }
            seen.store(i, Ordering::SeqCst);
        }
        ringer.join().expect("ringer");
    }
}
