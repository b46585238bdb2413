//! The peak resident memory of a child process, as the kernel counted it (`wait4`'s
//! `ru_maxrss`, the child's VmHWM), shared by `tests/memory.rs` and `benches/memory.rs`.

use std::process::{Child, Command, ExitStatus, Stdio};

/// Run `cmd` to its end (stdout and stderr kept) and give its exit status, its peak
/// resident set in KiB and what it wrote.
pub fn run_measured(cmd: &mut Command) -> (ExitStatus, u64, String, String) {
    let child: Child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {cmd:?}: {e}"));
    let pid = i32::try_from(child.id()).unwrap_or_else(|_| panic!("pid out of range"));
    let out = read_all(child);
    let mut status = 0;
    // SAFETY: an all-zero rusage is a valid value; wait4 fills it.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: the child is ours and not yet reaped (`read_all` only read its pipes).
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4: {}", std::io::Error::last_os_error());
    let status = std::os::unix::process::ExitStatusExt::from_raw(status);
    let max_kb = u64::try_from(usage.ru_maxrss).unwrap_or(0);
    (status, max_kb, out.0, out.1)
}

/// Read the child's stdout and stderr to their ends without reaping it.
fn read_all(mut child: Child) -> (String, String) {
    use std::io::Read;
    let mut err = child.stderr.take();
    let t = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(e) = &mut err {
            let _ = e.read_to_string(&mut s);
        }
        s
    });
    let mut out = String::new();
    if let Some(o) = &mut child.stdout {
        let _ = o.read_to_string(&mut out);
    }
    let err = t.join().unwrap_or_default();
    // Dropping a `Child` neither kills nor waits for it: wait4 reaps it.
    drop(child);
    (out, err)
}
