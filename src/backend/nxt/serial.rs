//! The Bluetooth serial transport: a tty (`/dev/rfcomm0`, or the virtual brick's
//! pseudo-terminal) in raw mode, each telegram preceded by its 2-byte little-endian
//! length, replies read with a time-out.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::os::fd::AsFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use nix::sys::termios::{self, SetArg};

use super::codec::{BtDeframer, bt_frame};

/// What can go wrong on a link to a brick.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("{}: cannot open: {source}", .path.display())]
    Open {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: not a serial port or cannot be put in raw mode: {source}", .path.display())]
    Raw {
        path: PathBuf,
        #[source]
        source: nix::Error,
    },
    #[error("{}: write failed: {source}", .path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: read failed (link dropped?): {source}", .path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: no reply within {timeout_ms} ms", .path.display())]
    Timeout { path: PathBuf, timeout_ms: u64 },
    #[error("{}: the link closed", .path.display())]
    Closed { path: PathBuf },
    #[error("{}: garbage on the line: {why}", .path.display())]
    Garbage { path: PathBuf, why: String },
    #[error(
        "{}: in use by another program (another nxtscope?) for {waited_s} s: one client at a time on a brick's link",
        .path.display()
    )]
    Busy { path: PathBuf, waited_s: f64 },
}

/// A way to move telegrams to a brick and back.
pub trait Transport: Send {
    /// A short name for messages: "serial:/dev/rfcomm0", "usb 1-2".
    fn name(&self) -> String;
    /// Send one telegram (type byte first).
    fn send(&mut self, telegram: &[u8]) -> Result<(), LinkError>;
    /// Receive one telegram, waiting at most `timeout`.
    fn recv(&mut self, timeout: Duration) -> Result<Vec<u8>, LinkError>;
    /// Throw away whatever has arrived and not been read (a late reply to an earlier
    /// command), so that the next reply read is the next one sent.
    fn discard_input(&mut self) {}
}

/// A Bluetooth serial port (or a pty that behaves like one).
pub struct SerialTransport {
    path: PathBuf,
    file: File,
    deframer: BtDeframer,
}

impl SerialTransport {
    /// Open `path` read-write, without making it the controlling terminal, in raw mode.
    pub fn open(path: &Path) -> Result<SerialTransport, LinkError> {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(nix::libc::O_NOCTTY)
            .open(path)
            .map_err(|source| LinkError::Open {
                path: path.to_path_buf(),
                source,
            })?;
        lock(&file, path)?;
        set_raw(&file).map_err(|source| LinkError::Raw {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(SerialTransport {
            path: path.to_path_buf(),
            file,
            deframer: BtDeframer::default(),
        })
    }
}

/// How long a client waits for one that is leaving the link (its last stop in flight).
const LOCK_WAIT: Duration = Duration::from_secs(3);

/// Take the link for this client alone: an exclusive advisory lock (`flock`) on the
/// port, which goes with the process, however it ends. Two clients on one serial link
/// take each other's replies and both fail with time-outs; the second is told instead.
/// A client that is just leaving (its motors' stop still in flight) is waited for.
fn lock(file: &File, path: &Path) -> Result<(), LinkError> {
    let start = Instant::now();
    loop {
        match file.try_lock() {
            Ok(()) => return Ok(()),
            Err(std::fs::TryLockError::WouldBlock) if start.elapsed() < LOCK_WAIT => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(LinkError::Busy {
                    path: path.to_path_buf(),
                    waited_s: LOCK_WAIT.as_secs_f64(),
                });
            }
            // A port that cannot be locked (some filesystems) is used without it.
            Err(std::fs::TryLockError::Error(_)) => return Ok(()),
        }
    }
}

/// Raw mode: no echo, no line discipline, 8-bit clean.
pub fn set_raw(fd: impl AsFd) -> Result<(), nix::Error> {
    let mut t = termios::tcgetattr(&fd)?;
    termios::cfmakeraw(&mut t);
    termios::tcsetattr(&fd, SetArg::TCSANOW, &t)
}

/// Wait until `fd` is readable or `deadline` passes; returns whether it is readable.
pub fn wait_readable(fd: impl AsFd, deadline: Instant) -> Result<bool, std::io::Error> {
    let left = deadline.saturating_duration_since(Instant::now());
    let ms = u16::try_from(left.as_millis()).unwrap_or(u16::MAX);
    let mut fds = [PollFd::new(fd.as_fd(), PollFlags::POLLIN)];
    match poll(&mut fds, PollTimeout::from(ms)) {
        Ok(0) => Ok(false),
        Ok(_) => Ok(true),
        // A signal: look again until the deadline.
        Err(nix::Error::EINTR) => wait_readable(fd, deadline),
        Err(e) => Err(std::io::Error::from(e)),
    }
}

impl Transport for SerialTransport {
    fn name(&self) -> String {
        format!("serial:{}", self.path.display())
    }

    fn discard_input(&mut self) {
        let _ = termios::tcflush(&self.file, termios::FlushArg::TCIFLUSH);
        self.deframer = BtDeframer::default();
    }

    fn send(&mut self, telegram: &[u8]) -> Result<(), LinkError> {
        self.file
            .write_all(&bt_frame(telegram))
            .map_err(|source| LinkError::Write {
                path: self.path.clone(),
                source,
            })
    }

    fn recv(&mut self, timeout: Duration) -> Result<Vec<u8>, LinkError> {
        let deadline = Instant::now() + timeout;
        let mut buf = [0u8; 256];
        loop {
            match self.deframer.next_telegram() {
                Ok(Some(t)) => return Ok(t),
                Ok(None) => {}
                Err(e) => {
                    return Err(LinkError::Garbage {
                        path: self.path.clone(),
                        why: e.to_string(),
                    });
                }
            }
            let readable =
                wait_readable(&self.file, deadline).map_err(|source| LinkError::Read {
                    path: self.path.clone(),
                    source,
                })?;
            if !readable {
                return Err(LinkError::Timeout {
                    path: self.path.clone(),
                    timeout_ms: timeout.as_millis() as u64,
                });
            }
            match self.file.read(&mut buf) {
                Ok(0) => {
                    return Err(LinkError::Closed {
                        path: self.path.clone(),
                    });
                }
                Ok(n) => self.deframer.push(&buf[..n]),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(source) => {
                    return Err(LinkError::Read {
                        path: self.path.clone(),
                        source,
                    });
                }
            }
        }
    }
}
