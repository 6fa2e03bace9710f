//! The read-only player of `hwirl watch`: tracks through one traffic (from
//! [`crate::demo::side_by_side`]) shown frame by frame, as a pure state machine (frame,
//! pause, quit), drawn by [`crate::tui::view`].

use crate::demo::side_by_side::{Agreement, Track, TrafficOrigin};
use crate::tui::play::{Input, Key};

/// The read-only player: tracks on one traffic, the frame shown, paused or not.
///
/// A tick shows the next frame; at the last frame it stays (the counters are final) until
/// the viewer quits. While paused, the arrows step one frame back or forward.
#[derive(Debug, Clone)]
pub struct Watch {
    tracks: Vec<Track>,
    origin: TrafficOrigin,
    frame: usize,
    paused: bool,
    quit: bool,
}

impl Watch {
    /// A player at frame 0. All tracks must be drives through one traffic (as
    /// [`crate::demo::drive_through`] returns them); the shortest one sets the last frame.
    pub fn new(tracks: Vec<Track>, origin: TrafficOrigin) -> Watch {
        Watch {
            tracks,
            origin,
            frame: 0,
            paused: false,
            quit: false,
        }
    }

    /// Apply one input.
    pub fn handle(&mut self, input: Input) {
        let last = self.last_frame();
        match input {
            Input::Tick if !self.paused => self.frame = (self.frame + 1).min(last),
            Input::Key(Key::Pause) => self.paused = !self.paused,
            Input::Key(Key::Quit) => self.quit = true,
            Input::Key(Key::Right) if self.paused => self.frame = (self.frame + 1).min(last),
            Input::Key(Key::Left) if self.paused => self.frame = self.frame.saturating_sub(1),
            _ => {}
        }
    }

    /// The tracks shown.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// Where the traffic came from.
    pub fn origin(&self) -> &TrafficOrigin {
        &self.origin
    }

    /// The frame shown, `0..=last_frame()`: the number of steps driven so far.
    pub fn frame(&self) -> usize {
        self.frame
    }

    /// The last frame (the number of steps of the shortest track).
    pub fn last_frame(&self) -> usize {
        self.tracks.iter().map(Track::steps).min().unwrap_or(0)
    }

    /// Whether the player is paused.
    pub fn is_paused(&self) -> bool {
        self.paused
    }

    /// Whether the last frame is shown.
    pub fn is_finished(&self) -> bool {
        self.frame >= self.last_frame()
    }

    /// Whether the viewer quit.
    pub fn has_quit(&self) -> bool {
        self.quit
    }

    /// Collisions of track `i` up to the frame shown.
    pub fn collisions(&self, i: usize) -> u32 {
        self.tracks
            .get(i)
            .map_or(0, |t| t.summary(self.frame).collisions())
    }

    /// One line on where the watch was left: the frame, each track's collisions and the
    /// similarity of two tracks, e.g. `tick 1200/1200, seed 7: LM3 0 collisions, LN 0
    /// collisions, similarity 86.1% (1033/1200)`.
    pub fn summary_line(&self) -> String {
        let mut parts: Vec<String> = (0..self.tracks.len())
            .map(|i| format!("{} {} collisions", self.tracks[i].name, self.collisions(i)))
            .collect();
        if let Some(a) = self.agreement() {
            parts.push(format!("similarity {a}"));
        }
        format!(
            "tick {}/{}, {}: {}",
            self.frame,
            self.last_frame(),
            self.origin,
            parts.join(", ")
        )
    }

    /// The running agreement of the first two tracks up to the frame shown, if there are
    /// two.
    pub fn agreement(&self) -> Option<Agreement> {
        match self.tracks.as_slice() {
            [a, b, ..] => Some(a.agreement(b, self.frame)),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo::side_by_side::drive_through;
    use crate::demo::source::Driver;
    use hwirl_core::highway::{Action, Lane, State, TrafficModel};
    use hwirl_core::style::Style;

    /// A pair whose agreement is known from the traffic alone: LA always steers to lane
    /// 1; the other steers to lane 1 too unless the middle lane's car is at an even
    /// distance, then to lane 3. Neither looks at its own lane, so they agree exactly at
    /// the steps whose frame has an odd middle-lane distance.
    #[test]
    fn running_similarity_is_right_on_a_constructed_pair() {
        let even_goes_right = |s: State| {
            let lane = if s.distances()[1].is_multiple_of(2) {
                Lane::Right
            } else {
                Lane::Left
            };
            Action::steer_to(lane)
        };
        let drivers = [
            Driver::policy("LA", Style::LA),
            Driver::policy("odd", even_goes_right),
        ];
        let (traffic, tracks) = drive_through(&drivers, &TrafficModel::DEFAULT, 5, 600).unwrap();
        for steps in [0, 1, 17, 600] {
            let odd = traffic.frames[..steps]
                .iter()
                .filter(|d| d[1] % 2 == 1)
                .count();
            let got = tracks[0].agreement(&tracks[1], steps);
            assert_eq!(
                (got.same as usize, got.total as usize),
                (odd, steps),
                "{steps} steps"
            );
        }
        let whole = tracks[0].agreement(&tracks[1], 600);
        assert!(whole.same > 0 && whole.same < 600, "{whole}");
        let mut w = Watch::new(tracks, traffic.origin);
        for _ in 0..17 {
            w.handle(Input::Tick);
        }
        let odd = traffic.frames[..17]
            .iter()
            .filter(|d| d[1] % 2 == 1)
            .count() as u32;
        assert_eq!(
            w.agreement(),
            Some(Agreement {
                same: odd,
                total: 17
            })
        );
    }

    #[test]
    fn watch_advances_pauses_steps_and_stops_at_the_end() {
        let drivers = [
            Driver::policy("LA", Style::LA),
            Driver::policy("MA", Style::MA),
        ];
        let (traffic, tracks) = drive_through(&drivers, &TrafficModel::DEFAULT, 2, 5).unwrap();
        let mut w = Watch::new(tracks, traffic.origin);
        assert_eq!(w.agreement(), Some(Agreement::default()));
        w.handle(Input::Tick);
        w.handle(Input::Tick);
        assert_eq!(w.frame(), 2);
        assert_eq!(w.agreement(), Some(Agreement { same: 0, total: 2 }));
        w.handle(Input::Key(Key::Pause));
        w.handle(Input::Tick);
        assert_eq!(w.frame(), 2);
        w.handle(Input::Key(Key::Left));
        assert_eq!(w.frame(), 1);
        w.handle(Input::Key(Key::Pause));
        for _ in 0..10 {
            w.handle(Input::Tick);
        }
        assert!(w.is_finished() && !w.has_quit());
        assert_eq!(w.frame(), 5);
        w.handle(Input::Key(Key::Quit));
        assert!(w.has_quit());
        let collisions = w.collisions(0);
        assert_eq!(
            w.summary_line(),
            format!(
                "tick 5/5, seed 2: LA {collisions} collisions, MA {} collisions, similarity 0.0% (0/5)",
                w.collisions(1)
            )
        );
    }
}
