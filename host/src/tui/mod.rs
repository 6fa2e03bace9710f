//! The terminal UI (cargo feature `tui`, on by default): driving by hand and watching
//! drivers, with ratatui on any backend.
//!
//! | module | what it holds |
//! | --- | --- |
//! | [`play`] | driving by hand: the game as a pure state machine over keys and clock ticks |
//! | [`watch`] | the read-only player of several drivers' tracks |
//! | `view` | the terminal view of the highway (ratatui, any backend) |
//! | `terminal` | the interactive sessions of `hwirl play` and `hwirl watch` in a real terminal |
//!
//! ```
//! use hwirl::core::highway::{Lane, State};
//! use hwirl::tui::{PANE_HEIGHT, RoadPane};
//!
//! // The road as `hwirl watch` draws it, as plain text.
//! let state = State::new(Lane::Middle, [8, 9, 0]).unwrap();
//! let text = RoadPane { state, title: "LN", note: "0 collisions".into() }.text();
//! assert_eq!(text.lines().count(), usize::from(PANE_HEIGHT));
//! ```

pub(crate) mod play;
pub(crate) mod terminal;
pub(crate) mod view;
pub(crate) mod watch;

pub use play::{Game, Input, Key, Pace, PlayConfig};
pub use terminal::{
    InputSource, SessionError, TerminalInput, play, play_session, watch, watch_session,
};
pub use view::{PANE_HEIGHT, PANE_WIDTH, RoadPane};
pub use watch::Watch;
