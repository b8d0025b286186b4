//! SIGINT / SIGTERM for the stop policy, through signal-hook: the first signal asks the loop to
//! land what flies and stop; a second one ends the process at once with [`FORCED_EXIT_CODE`].

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use signal_hook::consts::{SIGINT, SIGTERM};

/// Exit status when a second signal forces the exit (128 + SIGINT, as a shell reports it).
pub const FORCED_EXIT_CODE: i32 = 130;

/// The stop request a signal raises.
#[derive(Clone, Debug)]
pub struct StopSignal {
    flag: Arc<AtomicBool>,
}

impl StopSignal {
    /// Installs the handlers: the first SIGINT / SIGTERM sets the flag, the next one (the
    /// flag already set) exits the process with [`FORCED_EXIT_CODE`].
    pub fn install() -> io::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [SIGINT, SIGTERM] {
            // Registered first, so it sees the flag before this signal's own store.
            signal_hook::flag::register_conditional_shutdown(
                sig,
                FORCED_EXIT_CODE,
                Arc::clone(&flag),
            )?;
            signal_hook::flag::register(sig, Arc::clone(&flag))?;
        }
        Ok(Self { flag })
    }

    /// A flag no signal sets (a caller stops the loop through [`StopSignal::request`]).
    pub fn manual() -> Self {
        Self {
            flag: Arc::new(AtomicBool::new(false)),
        }
    }

    /// Asks the loop to stop, as a first signal does.
    pub fn request(&self) {
        self.flag.store(true, Ordering::SeqCst);
    }

    /// True once a stop was requested.
    pub fn requested(&self) -> bool {
        self.flag.load(Ordering::SeqCst)
    }
}
