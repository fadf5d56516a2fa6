//! Clean stops on SIGINT and SIGTERM. The handlers only record which signal came; the
//! run loop asks [`Stop::requested`] between steps, finishes the step it is in, closes
//! every part, writes a checkpoint and the binary exits with 128 + the signal's number
//! (130 for SIGINT, 143 for SIGTERM). A second signal while the first is being handled
//! ends the process at once, as the signal's default action would (the open parts stay
//! `.tmp`; `wormsim resume` continues from the last checkpoint).

use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::flag;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// A signal that asks a run to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// SIGINT (Ctrl-C).
    Interrupt,
    /// SIGTERM (`kill`, a batch system's time limit).
    Terminate,
}

impl Signal {
    /// The signal's number (2 for SIGINT, 15 for SIGTERM).
    pub fn number(self) -> i32 {
        match self {
            Signal::Interrupt => SIGINT,
            Signal::Terminate => SIGTERM,
        }
    }

    fn from_number(number: usize) -> Option<Self> {
        [Signal::Interrupt, Signal::Terminate]
            .into_iter()
            .find(|s| s.number() as usize == number)
    }

    /// The conventional name, e.g. "SIGINT".
    pub fn name(self) -> &'static str {
        match self {
            Signal::Interrupt => "SIGINT",
            Signal::Terminate => "SIGTERM",
        }
    }

    /// The exit code of a run stopped by this signal: 128 + its number.
    pub fn exit_code(self) -> u8 {
        128 + self.number() as u8
    }
}

/// The number of the last stop signal received (0: none).
static RECEIVED: AtomicUsize = AtomicUsize::new(0);
/// Set by the first stop signal; arms the immediate exit on the second.
static ARMED: AtomicBool = AtomicBool::new(false);

/// Where the run loop learns whether it should stop.
#[derive(Debug, Clone, Copy)]
pub struct Stop {
    received: Option<&'static AtomicUsize>,
}

impl Stop {
    /// Never asks to stop (library use, tests).
    pub fn never() -> Self {
        Self { received: None }
    }

    /// Install the SIGINT and SIGTERM handlers and return the stop they report to.
    pub fn on_signals() -> std::io::Result<Self> {
        for signal in [Signal::Interrupt, Signal::Terminate] {
            let number = signal.number();
            // Registered first, so it sees ARMED as the previous signal left it.
            flag::register_conditional_default(number, &ARMED)?;
            flag::register(number, &ARMED)?;
            flag::register_usize(number, &RECEIVED, number as usize)?;
        }
        Ok(Self {
            received: Some(&RECEIVED),
        })
    }

    /// The signal that asked to stop, if one has.
    pub fn requested(&self) -> Option<Signal> {
        self.received
            .and_then(|r| Signal::from_number(r.load(Ordering::SeqCst)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_are_128_plus_the_signal_number() {
        assert_eq!(Signal::Interrupt.exit_code(), 130);
        assert_eq!(Signal::Terminate.exit_code(), 143);
        assert_eq!(Signal::from_number(15), Some(Signal::Terminate));
        assert_eq!(Signal::from_number(0), None);
        assert_eq!(Stop::never().requested(), None);
    }
}
