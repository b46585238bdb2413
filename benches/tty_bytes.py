#!/usr/bin/env python3
"""Measure what the TUI costs a terminal: bytes written per second and CPU use.

Runs `nxtscope` (the TUI, simulated motor) in a pseudo-terminal of 120x40, lets it run
an experiment (a set-point step every 2 s in mode 2), reads everything it writes for
DURATION seconds, then quits it with `q`. Prints bytes/s (median over 1 s windows), the
process's CPU use from /proc (user + system time over the wall time), and the loop
statistics nxtscope prints when it exits.

usage: python3 benches/tty_bytes.py [path/to/nxtscope] [duration_s] [extra nxtscope args]
"""
import fcntl
import os
import pty
import select
import statistics
import struct
import sys
import termios
import time

exe = sys.argv[1] if len(sys.argv) > 1 else "target/release/nxtscope"
duration = float(sys.argv[2]) if len(sys.argv) > 2 else 10.0
extra = sys.argv[3:]
logs = "/tmp/nxtscope-tty-bench-logs"

pid, fd = pty.fork()
if pid == 0:
    os.execv(exe, [exe, "--logs", logs] + extra)

fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
os.kill(pid, 28)  # SIGWINCH: take the size


def clk():
    with open(f"/proc/{pid}/stat") as f:
        parts = f.read().rsplit(")", 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")


start = time.monotonic()
windows = []
count = 0
win_start = start
next_step = start + 1.0
cpu0 = None
t_cpu0 = None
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
        # The first second (start-up, first full frame) is not counted.
        if now - start >= 1.0:
            if cpu0 is None:
                cpu0, t_cpu0 = clk(), now
            count += len(data)
    if now - win_start >= 1.0:
        if now - start >= 2.0:
            windows.append(count)
        count = 0
        win_start = now
cpu1, t_cpu1 = clk(), time.monotonic()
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
print(f"terminal 120x40, {duration:.0f} s, a 500 deg step every 2 s")
print(f"bytes/s: median {statistics.median(windows):.0f}, max {max(windows)} over {len(windows)} windows of 1 s")
print(f"CPU: {100 * (cpu1 - cpu0) / (t_cpu1 - t_cpu0):.1f} % of one core")
for line in tail.decode(errors="replace").splitlines():
    if "loop" in line:
        print(line.strip())
