//! A real NXT brick (being built, issue 5): the direct-command protocol codec so far.
//! The transports (USB, Bluetooth serial) and the backend on top of them follow.

pub mod codec;
