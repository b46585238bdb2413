#!/usr/bin/env python3
"""What the TUI costs a terminal and how steady its loop runs, in one run.

For each display (roll, sweep) and each priority the machine allows (a real-time one,
when it can be had, and a normal one: as root, CAP_SYS_NICE is dropped for that run,
so the loop gets what an ordinary student account gets), runs `nxtscope` (the TUI, the
simulated motor, mode 2) in a pseudo-terminal of 120x40 with a 500 deg set-point step
every 2 s, reads everything it writes for DURATION seconds, then quits it with `q`.
Beside it, at the same time, a plain Python loop sleeps 20 ms at a time: its
|period - 20 ms| is the yardstick for the loop's (the same priority as nxtscope's).

First, per priority, the machine's floor: the Python loop alone, with nothing of
nxtscope's running (what no program's loop can beat on this machine). Then, per run: bytes/s (median and max over 1 s windows), the process's CPU use from
/proc (user + system time over the wall time), the loop's |period - 20 ms| p99 and max
as nxtscope reports them on its way out, and the Python loop's p99 and max.

usage: python3 benches/tty_bytes.py [path/to/nxtscope] [duration_s] [extra nxtscope args]
"""
import ctypes
import fcntl
import os
import pty
import re
import select
import statistics
import struct
import subprocess
import sys
import termios
import time

exe = sys.argv[1] if len(sys.argv) > 1 else "target/release/nxtscope"
duration = float(sys.argv[2]) if len(sys.argv) > 2 else 15.0
extra = sys.argv[3:]
logs = "/tmp/nxtscope-tty-bench-logs"

PR_CAPBSET_DROP = 24
CAP_SYS_NICE = 23

# The yardstick: a plain Python loop of 20 ms sleeps, for `duration` seconds; prints
# the p99 and the max of |period - 20 ms| in ms. With `rt`, at SCHED_FIFO 10 first.
PY_LOOP = r"""
import os, sys, time
if sys.argv[2] == "rt":
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
end = time.monotonic() + float(sys.argv[1])
last = time.monotonic()
errs = []
while last < end:
    time.sleep(0.02)
    now = time.monotonic()
    errs.append(abs(now - last - 0.02) * 1e3)
    last = now
errs.sort()
print(f"{errs[int(0.99 * (len(errs) - 1))]:.3f} {errs[-1]:.3f}")
"""


def realtime_allowed():
    """Whether this process may take SCHED_FIFO (root, CAP_SYS_NICE, an rtprio limit)."""
    try:
        r = subprocess.run(
            [sys.executable, "-c", "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))"],
            capture_output=True,
        )
        return r.returncode == 0
    except OSError:
        return False


def drop_realtime():
    """In the child before exec: no CAP_SYS_NICE, so no real-time priority and no
    negative nice (as an ordinary account). Harmless where it is not held."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_CAPBSET_DROP, CAP_SYS_NICE, 0, 0, 0)


def cpu_s(pid):
    with open(f"/proc/{pid}/stat") as f:
        parts = f.read().rsplit(")", 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")


def run(display, rt):
    yard = subprocess.Popen(
        [sys.executable, "-c", PY_LOOP, str(duration + 1.0), "rt" if rt else "normal"],
        stdout=subprocess.PIPE,
        preexec_fn=None if rt else drop_realtime,
        text=True,
    )
    pid, fd = pty.fork()
    if pid == 0:
        if not rt:
            drop_realtime()
        os.execv(exe, [exe, "--logs", logs, "--display", display] + extra)
    fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
    os.kill(pid, 28)  # SIGWINCH: take the size
    start = time.monotonic()
    windows = []
    count = 0
    win_start = start
    next_step = start + 1.0
    cpu0 = t_cpu0 = None
    while True:
        now = time.monotonic()
        if now - start >= duration + 1.0:
            break
        if now >= next_step:
            os.write(fd, b"s")
            next_step += 2.0
        r, _, _ = select.select([fd], [], [], 0.05)
        if r:
            try:
                data = os.read(fd, 65536)
            except OSError:
                break
            # The first second (start-up, the first full frame) is not counted.
            if now - start >= 1.0:
                count += len(data)
        if cpu0 is None and now - start >= 1.0:
            cpu0, t_cpu0 = cpu_s(pid), now
        if now - win_start >= 1.0:
            if now - start >= 2.0:
                windows.append(count)
            count = 0
            win_start = now
    cpu1, t_cpu1 = cpu_s(pid), time.monotonic()
    os.write(fd, b"q")
    tail = b""
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        r, _, _ = select.select([fd], [], [], 0.1)
        if r:
            try:
                chunk = os.read(fd, 65536)
            except OSError:
                break
            if not chunk:
                break
            tail += chunk
    os.waitpid(pid, 0)
    yard_out, _ = yard.communicate()
    text = tail.decode(errors="replace")
    m = re.search(r"\|error\| p99 ([0-9.]+) ms, max ([0-9.]+) ms, ([a-z -]+)", text)
    core = re.search(r"on core ([0-9]+) of its own", text)
    where = f", on core {core.group(1)}" if core else ", not pinned"
    loop = f"p99 {m.group(1)} ms, max {m.group(2)} ms ({m.group(3).split(' (')[0].strip()}{where})" if m else "not reported"
    py = yard_out.split()
    return {
        "median": statistics.median(windows),
        "max": max(windows),
        "cpu": 100 * (cpu1 - cpu0) / (t_cpu1 - t_cpu0),
        "loop": loop,
        "python": f"p99 {py[0]} ms, max {py[1]} ms" if len(py) == 2 else "not measured",
    }


def floor(rt):
    """The machine's own floor: the Python loop with nothing else of ours running."""
    r = subprocess.run(
        [sys.executable, "-c", PY_LOOP, str(duration), "rt" if rt else "normal"],
        capture_output=True,
        preexec_fn=None if rt else drop_realtime,
        text=True,
    )
    py = r.stdout.split()
    return f"p99 {py[0]} ms, max {py[1]} ms" if len(py) == 2 else "not measured"


priorities = [True, False] if realtime_allowed() else [False]
print(f"terminal 120x40, {duration:.0f} s a run, a 500 deg step every 2 s")
for rt in priorities:
    prio = "real-time" if rt else "normal priority"
    print(f"floor {prio}: python sleep loop alone, nothing else running: {floor(rt)}")
for rt in priorities:
    for display in ["roll", "sweep"]:
        r = run(display, rt)
        prio = "real-time" if rt else "normal priority"
        print(f"{display:5} {prio}: bytes/s median {r['median']:.0f}, max {r['max']}; "
              f"CPU {r['cpu']:.1f} %")
        print(f"      loop |period - 20 ms| {r['loop']}; python sleep loop beside it {r['python']}")
