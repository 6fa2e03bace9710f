//! Interrupted runs leave nothing behind: on SIGINT, SIGTERM or SIGHUP the staging folders
//! of unfinished outputs (one may hold a fresh secret key) are removed, then the process
//! dies of the signal as it would have without a handler.

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};

/// Watch for the signals on a thread of its own (the clean-up runs there, not in a signal
/// handler). Without the watch (the signals cannot be registered) a run still works, and
/// the next run removes what it left ([`crate::io::output_set::remove_stale`]).
pub(crate) fn clean_up_on_signals() {
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            crate::io::output_set::remove_unfinished();
            // Die of the signal itself (the exit status a shell expects); should that fail,
            // the conventional status 128 + signal.
            let _ = signal_hook::low_level::emulate_default_handler(signal);
            std::process::exit(128 + signal);
        }
    });
}
