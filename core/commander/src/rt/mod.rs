//! Real-time scheduling: absolute-deadline periodic timer, SCHED_FIFO / mlockall / pinning, tick statistics.
//!
//! [`setup`] prepares the calling thread (lock memory, pin to a CPU, SCHED_FIFO, prefault the
//! stack) under a [`RealtimePolicy`]; [`PeriodicTimer`] sleeps to absolute deadlines on
//! `CLOCK_MONOTONIC` (`clock_nanosleep` with `TIMER_ABSTIME`), optionally spinning the last
//! microseconds, and skips missed periods instead of bursting. [`hist`] holds the fixed-bucket
//! histograms, [`queue`] the loop ↔ control queues, [`bench`] the `coflyers bench-rt` probe.

pub mod bench;
pub mod hist;
pub mod queue;

use serde::{Deserialize, Serialize};

/// What to do when real-time setup fails.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RealtimePolicy {
    /// Do not try (ordinary thread).
    Off,
    /// Try; on failure warn (naming what failed and why) and continue without it.
    #[default]
    Prefer,
    /// Try; on failure refuse to start.
    Require,
}

/// Real-time settings of the loop thread.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RealtimeConfig {
    pub policy: RealtimePolicy,
    /// SCHED_FIFO priority, 1..=99.
    pub priority: i32,
    /// CPU to pin to; `None` = the last CPU the process may use.
    pub cpu: Option<usize>,
    /// Sleep until this long before each deadline, then spin on the clock, µs (0 = no spin).
    pub spin_us: u32,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
    pub lock_memory: bool,
    /// Stack touched up front so that the loop never page-faults on it, KiB.
    pub prefault_stack_kib: usize,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            policy: RealtimePolicy::Prefer,
            priority: 80,
            cpu: None,
            spin_us: 0,
            lock_memory: true,
            prefault_stack_kib: 256,
        }
    }
}

/// Real-time setup failed under [`RealtimePolicy::Require`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("real-time setup, {step}: {message}")]
pub struct RtError {
    /// `mlockall`, `pin`, `sched_fifo` or `config`.
    pub step: &'static str,
    pub message: String,
}

/// What [`setup`] achieved.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RtReport {
    pub locked_memory: bool,
    pub pinned_cpu: Option<usize>,
    /// SCHED_FIFO priority in effect, if any.
    pub fifo_priority: Option<i32>,
    /// What failed (Prefer policy), one line each.
    pub warnings: Vec<String>,
}

impl RtReport {
    /// True if the thread runs under SCHED_FIFO.
    pub fn realtime(&self) -> bool {
        self.fifo_priority.is_some()
    }
}

fn errno_text(code: i32, fix: &str) -> String {
    let err = std::io::Error::from_raw_os_error(code);
    if code == libc::EPERM {
        format!("{err} ({fix})")
    } else {
        err.to_string()
    }
}

/// CPUs the calling thread may run on (elsewhere than Linux: all of them).
pub fn allowed_cpus() -> Vec<usize> {
    #[cfg(target_os = "linux")]
    // SAFETY: a zeroed cpu_set_t is a valid empty set; the call fills it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
    #[cfg(not(target_os = "linux"))]
    {
        (0..std::thread::available_parallelism().map_or(1, |n| n.get())).collect()
    }
}

fn lock_memory() -> Result<(), String> {
    // SAFETY: plain syscall.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        Ok(())
    } else {
        let code = std::io::Error::last_os_error().raw_os_error().unwrap_or(0);
        Err(format!(
            "mlockall(MCL_CURRENT|MCL_FUTURE) failed: {}",
            errno_text(
                code,
                "needs root or CAP_IPC_LOCK, or a memlock limit (ulimit -l) above the process size"
            )
        ))
    }
}

#[cfg(target_os = "linux")]
fn pin(cpu: Option<usize>) -> Result<usize, String> {
    let cpu = match cpu {
        Some(c) => c,
        None => *allowed_cpus()
            .last()
            .ok_or_else(|| "sched_getaffinity found no usable CPU".to_string())?,
    };
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(format!(
            "cpu {cpu} is beyond CPU_SETSIZE ({})",
            libc::CPU_SETSIZE
        ));
    }
    // SAFETY: a zeroed cpu_set_t is a valid empty set; the index is in range.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        Ok(cpu)
    } else {
        let err = std::io::Error::last_os_error();
        Err(format!(
            "sched_setaffinity to cpu {cpu} failed: {err} (allowed cpus: {:?})",
            allowed_cpus()
        ))
    }
}

/// CPU pinning needs `sched_setaffinity` (macOS has only affinity hints).
#[cfg(not(target_os = "linux"))]
fn pin(_cpu: Option<usize>) -> Result<usize, String> {
    Err("pinning to a CPU is supported on Linux only".to_string())
}

#[cfg(target_os = "linux")]
fn fifo(priority: i32) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: the calling thread's own handle and a valid parameter block.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(format!(
            "SCHED_FIFO priority {priority} refused: {}",
            errno_text(
                rc,
                "needs root or CAP_SYS_NICE / rtprio limit (ulimit -r, /etc/security/limits.conf)"
            )
        ))
    }
}

/// SCHED_FIFO through `pthread_setschedparam` is what we use on Linux; macOS has no SCHED_FIFO
/// for user threads (it has time-constraint policies, not wired up here).
#[cfg(not(target_os = "linux"))]
fn fifo(_priority: i32) -> Result<(), String> {
    Err("SCHED_FIFO is supported on Linux only".to_string())
}

/// Touches `kib` KiB of stack so that later use does not page-fault (memory must be locked to
/// keep it resident).
#[inline(never)]
pub fn prefault_stack(kib: usize) {
    const CHUNK: usize = 16 * 1024;
    fn touch(left: usize) {
        let mut buf = [0u8; CHUNK];
        for i in (0..CHUNK).step_by(4096) {
            // SAFETY: in bounds; volatile so the writes are not optimised away.
            unsafe { std::ptr::write_volatile(buf.as_mut_ptr().add(i), 1) };
        }
        std::hint::black_box(&mut buf);
        if left > CHUNK {
            touch(left - CHUNK);
        }
    }
    if kib > 0 {
        touch(kib * 1024);
    }
}

/// Prepares the calling thread for the loop: mlockall, pin to a CPU, SCHED_FIFO, prefault the
/// stack. Under `Prefer` every failure is warned about on stderr and listed in the report;
/// under `Require` the first failure is returned.
pub fn setup(cfg: &RealtimeConfig) -> Result<RtReport, RtError> {
    let mut report = RtReport::default();
    if cfg.policy == RealtimePolicy::Off {
        return Ok(report);
    }
    if !(1..=99).contains(&cfg.priority) {
        return Err(RtError {
            step: "config",
            message: format!("realtime.priority = {} is outside 1..=99", cfg.priority),
        });
    }
    let fail = |step: &'static str, message: String, report: &mut RtReport| {
        if cfg.policy == RealtimePolicy::Require {
            return Err(RtError { step, message });
        }
        eprintln!("warning: real-time setup, {step}: {message}; continuing without it");
        report.warnings.push(format!("{step}: {message}"));
        Ok(())
    };
    if cfg.lock_memory {
        match lock_memory() {
            Ok(()) => report.locked_memory = true,
            Err(m) => fail("mlockall", m, &mut report)?,
        }
    }
    match pin(cfg.cpu) {
        Ok(c) => report.pinned_cpu = Some(c),
        Err(m) => fail("pin", m, &mut report)?,
    }
    match fifo(cfg.priority) {
        Ok(()) => report.fifo_priority = Some(cfg.priority),
        Err(m) => fail("sched_fifo", m, &mut report)?,
    }
    prefault_stack(cfg.prefault_stack_kib);
    Ok(report)
}

/// Puts the calling thread back to SCHED_OTHER (used by the bench between cases).
pub fn reset_scheduler() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: the calling thread's own handle and a valid parameter block.
    unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_OTHER, &param) };
}

pub use coflyers_wire::timer::{PeriodicTimer, TickTime};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn off_policy_does_nothing() {
        let r = setup(&RealtimeConfig {
            policy: RealtimePolicy::Off,
            ..Default::default()
        })
        .unwrap();
        assert_eq!(r, RtReport::default());
    }

    #[test]
    fn prefer_warns_and_require_refuses_naming_the_step() {
        // A CPU that does not exist fails to pin on any machine, without touching the
        // scheduler of the test thread (memory locking and FIFO are off / reset below).
        let mut cfg = RealtimeConfig {
            policy: RealtimePolicy::Require,
            cpu: Some(100_000),
            lock_memory: false,
            prefault_stack_kib: 0,
            ..Default::default()
        };
        let e = std::thread::spawn({
            let cfg = cfg.clone();
            move || setup(&cfg)
        })
        .join()
        .unwrap()
        .unwrap_err();
        assert_eq!(e.step, "pin");
        assert!(e.to_string().contains("cpu 100000"), "{e}");
        cfg.policy = RealtimePolicy::Prefer;
        let r = std::thread::spawn(move || {
            let r = setup(&cfg);
            reset_scheduler();
            r
        })
        .join()
        .unwrap()
        .unwrap();
        assert_eq!(r.pinned_cpu, None);
        assert!(r.warnings.iter().any(|w| w.starts_with("pin:")), "{r:?}");
        let bad = setup(&RealtimeConfig {
            priority: 0,
            ..Default::default()
        })
        .unwrap_err();
        assert_eq!(bad.step, "config");
    }
}
