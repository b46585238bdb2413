//! Which CPU core the 20 ms loop runs on. Off by default; with `NXTSCOPE_PIN_LOOP=1`,
//! where the process may use two cores or more, the loop's thread takes one of its own
//! (the highest-numbered it may use) and every other thread of nxtscope (the screen's,
//! the datalog writer's) keeps off it. Needs no permission (`sched_setaffinity(2)` on
//! the process's own threads, inside the CPUs it is allowed). On one core, or off Linux,
//! nothing is pinned.
//!
//! Why off: measured with `benches/tty_bytes.py` on the 2-core development VM, a pinned
//! loop at normal priority had |period − 20 ms| p99 3.9 ms (roll) and 3.0 ms (sweep),
//! against 0.27 and 0.36 ms unpinned in the same session: a pinned thread cannot move to
//! the other core when its own is busy, and the scheduler's own placement does better.
//!
//! The plan is made once, from the CPUs the first thread that asks may use (the main
//! thread, before it narrows itself), and kept for the process.

use std::sync::OnceLock;

/// The loop's core and the cores everything else keeps to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CorePlan {
    /// The CPU the loop's thread is pinned to.
    pub loop_cpu: usize,
    /// The CPUs every other thread runs on (never empty, never holding `loop_cpu`).
    pub others: Vec<usize>,
}

impl CorePlan {
    /// The plan for a process allowed on `cpus` (in any order, repeats ignored): the
    /// highest one for the loop, the rest for the others; `None` below two CPUs, where
    /// there is no core to spare.
    pub fn for_cpus(cpus: &[usize]) -> Option<CorePlan> {
        let mut cpus = cpus.to_vec();
        cpus.sort_unstable();
        cpus.dedup();
        let loop_cpu = cpus.pop()?;
        if cpus.is_empty() {
            return None;
        }
        Some(CorePlan {
            loop_cpu,
            others: cpus,
        })
    }
}

/// The environment variable that turns pinning on (`NXTSCOPE_PIN_LOOP=1`), for a
/// machine where it measures better (see the module's doc).
pub const PIN_ENV: &str = "NXTSCOPE_PIN_LOOP";

/// The process's plan, made on the first call (see the module's doc).
pub fn plan() -> Option<&'static CorePlan> {
    static PLAN: OnceLock<Option<CorePlan>> = OnceLock::new();
    PLAN.get_or_init(|| {
        if !std::env::var(PIN_ENV).is_ok_and(|v| v.trim() == "1") {
            return None;
        }
        CorePlan::for_cpus(&os::allowed_cpus()?)
    })
    .as_ref()
}

/// Pin the calling thread (the loop's) to the plan's loop core. Returns that core, or
/// `None` where there is no plan or the OS refused.
pub fn pin_loop() -> Option<usize> {
    let plan = plan()?;
    os::set_cpus(&[plan.loop_cpu]).then_some(plan.loop_cpu)
}

/// Keep the calling thread (and the threads it starts from now on, which inherit its
/// CPUs) off the loop's core. Returns whether it was moved.
pub fn keep_off() -> bool {
    plan().is_some_and(|plan| os::set_cpus(&plan.others))
}

/// Where the loop ran, for its timing line: ", on core N of its own" when pinned,
/// nothing otherwise.
pub fn note(pinned_cpu: Option<usize>) -> String {
    pinned_cpu
        .map(|c| format!(", on core {c} of its own"))
        .unwrap_or_default()
}

#[cfg(target_os = "linux")]
mod os {
    /// The CPUs the calling thread may run on.
    pub(super) fn allowed_cpus() -> Option<Vec<usize>> {
        // SAFETY: an all-zero cpu_set_t is a valid empty set.
        let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
        // SAFETY: `set` is a valid cpu_set_t of the size given; pid 0 is the calling
        // thread.
        let r =
            unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
        if r != 0 {
            return None;
        }
        let max = 8 * std::mem::size_of::<libc::cpu_set_t>();
        // SAFETY: CPU_ISSET reads `set` at an index below its capacity.
        Some(
            (0..max)
                .filter(|&c| unsafe { libc::CPU_ISSET(c, &set) })
                .collect(),
        )
    }

    /// Restrict the calling thread to `cpus`; whether the OS accepted.
    pub(super) fn set_cpus(cpus: &[usize]) -> bool {
        // SAFETY: an all-zero cpu_set_t is a valid empty set.
        let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
        let max = 8 * std::mem::size_of::<libc::cpu_set_t>();
        for &c in cpus.iter().filter(|&&c| c < max) {
            // SAFETY: CPU_SET writes `set` at an index below its capacity.
            unsafe { libc::CPU_SET(c, &mut set) };
        }
        // SAFETY: `set` is a valid cpu_set_t of the size given; pid 0 is the calling
        // thread, and the call changes only where it may run.
        unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 }
    }
}

#[cfg(not(target_os = "linux"))]
mod os {
    pub(super) fn allowed_cpus() -> Option<Vec<usize>> {
        None
    }

    pub(super) fn set_cpus(_cpus: &[usize]) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_loop_takes_the_highest_cpu_and_the_others_the_rest() {
        assert_eq!(
            CorePlan::for_cpus(&[0, 1]),
            Some(CorePlan {
                loop_cpu: 1,
                others: vec![0]
            })
        );
        assert_eq!(
            CorePlan::for_cpus(&[5, 0, 2, 2]),
            Some(CorePlan {
                loop_cpu: 5,
                others: vec![0, 2]
            })
        );
    }

    #[test]
    fn the_note_names_the_core() {
        assert_eq!(note(Some(1)), ", on core 1 of its own");
        assert_eq!(note(None), "");
    }

    #[test]
    fn one_cpu_has_none_to_spare() {
        assert_eq!(CorePlan::for_cpus(&[3]), None);
        assert_eq!(CorePlan::for_cpus(&[3, 3]), None);
        assert_eq!(CorePlan::for_cpus(&[]), None);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_thread_is_pinned_where_it_was_told_and_can_be_moved_back() {
        // On a thread of its own, so that no other test's thread is narrowed.
        std::thread::spawn(|| {
            let cpus = os::allowed_cpus().expect("sched_getaffinity");
            assert!(!cpus.is_empty());
            let last = *cpus.last().expect("a cpu");
            assert!(os::set_cpus(&[last]));
            assert_eq!(os::allowed_cpus(), Some(vec![last]));
            // Widening again is allowed: the mask is the thread's, not a limit.
            assert!(os::set_cpus(&cpus));
            assert_eq!(os::allowed_cpus(), Some(cpus));
        })
        .join()
        .expect("the pinning thread");
    }
}
