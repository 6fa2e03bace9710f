//! Driving the highway by hand: the game as a pure state machine.
//!
//! A [`Game`] holds the core's [`Simulator`], the trajectory driven so far and the drive
//! summary. It changes only through [`Game::handle`], which takes one [`Input`]: a key
//! ([`Key`]) or a clock tick. Nothing here touches a terminal, so tests feed inputs and
//! check the trajectory; [`crate::tui::terminal`] connects the game to a real terminal and
//! [`crate::tui::view`] draws it.
//!
//! Two paces ([`Pace`]):
//!
//! * [`Pace::Clock`]: the simulator steps at every tick (10 Hz by default, as in the
//!   paper). Steering keys pressed between two ticks choose the lane the ego steers to at
//!   the next tick; without a key it keeps its lane.
//! * [`Pace::StepOnKey`]: every steering key is one step at once; ticks do nothing. For
//!   careful demonstrations.
//!
//! ```
//! use hwirl::core::highway::Lane;
//! use hwirl::tui::{Game, Input, Key, Pace, PlayConfig};
//!
//! let mut config = PlayConfig::default();
//! (config.steps, config.seed, config.pace) = (3, 3, Pace::StepOnKey);
//! let mut game = Game::new(config);
//! assert_eq!(game.state().lane(), Lane::Middle); // every drive starts in lane 2
//! game.handle(Input::Key(Key::Left));
//! game.handle(Input::Key(Key::Jump(Lane::OffRoadRight)));
//! game.handle(Input::Key(Key::Keep));
//! assert!(game.is_over());
//! let lanes: Vec<u8> = game.trajectory().iter().map(|s| s.action.index()).collect();
//! assert_eq!(lanes, [1, 4, 4]);
//! ```

use std::time::Duration;

use hwirl_core::highway::{Action, Lane, State, TrafficModel};
use hwirl_core::simulator::{DriveSummary, Simulator};
use ratatui::crossterm::event::{Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};

use crate::demo::drive::Step;

/// A key the game and the watcher understand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// Left arrow: one lane to the left (stays in lane 0 at the left edge).
    Left,
    /// Right arrow: one lane to the right (stays in lane 4 at the right edge).
    Right,
    /// A digit `0`..`4`: straight to that lane (the paper's five actions).
    Jump(Lane),
    /// Space: keep the current lane.
    Keep,
    /// `p`: pause or resume.
    Pause,
    /// `q`, Esc or Ctrl-C: stop.
    Quit,
}

impl Key {
    /// The key a terminal event stands for, if any (presses and repeats only, so a
    /// terminal that reports releases does not count a key twice).
    pub fn from_event(event: &Event) -> Option<Key> {
        let Event::Key(KeyEvent {
            code,
            modifiers,
            kind,
            ..
        }) = event
        else {
            return None;
        };
        if *kind == KeyEventKind::Release {
            return None;
        }
        Some(match code {
            KeyCode::Left => Key::Left,
            KeyCode::Right => Key::Right,
            KeyCode::Char(' ') => Key::Keep,
            KeyCode::Char('p' | 'P') => Key::Pause,
            KeyCode::Char('q' | 'Q') | KeyCode::Esc => Key::Quit,
            // Raw mode turns Ctrl-C into a key instead of a signal.
            KeyCode::Char('c') if modifiers.contains(KeyModifiers::CONTROL) => Key::Quit,
            KeyCode::Char(c @ '0'..='4') => Key::Jump(Lane::from_index(*c as u8 - b'0')?),
            _ => return None,
        })
    }
}

/// One input to a state machine of this crate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// A key press.
    Key(Key),
    /// A clock tick (one period of the configured rate has passed).
    Tick,
    /// Nothing changed but the screen must be drawn again (the terminal was resized).
    Redraw,
}

/// How the simulation advances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// One step per clock tick, at `hz` ticks per second.
    Clock {
        /// Ticks per second (the paper's simulation runs at 10 Hz).
        hz: f64,
    },
    /// One step per steering key; no clock.
    StepOnKey,
}

impl Pace {
    /// The time between two ticks, or `None` without a clock. Rates that are not positive
    /// and finite have no clock either.
    pub fn period(self) -> Option<Duration> {
        match self {
            Pace::Clock { hz } if hz.is_finite() && hz > 0.0 => {
                Duration::try_from_secs_f64(1.0 / hz).ok()
            }
            Pace::Clock { .. } | Pace::StepOnKey => None,
        }
    }
}

/// What a game runs with.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct PlayConfig {
    /// Number of steps in the drive (1200: the paper's two-minute demonstrations).
    pub steps: u32,
    /// Seed of the traffic simulator.
    pub seed: u64,
    /// How the simulation advances.
    pub pace: Pace,
    /// The traffic model.
    pub traffic: TrafficModel,
}

impl Default for PlayConfig {
    fn default() -> Self {
        PlayConfig {
            steps: 1200,
            seed: 3,
            pace: Pace::Clock { hz: 10.0 },
            traffic: TrafficModel::DEFAULT,
        }
    }
}

/// A drive by hand: the simulator, what was driven and the keys not yet acted on.
#[derive(Debug, Clone)]
pub struct Game {
    config: PlayConfig,
    sim: Simulator,
    trajectory: Vec<Step>,
    summary: DriveSummary,
    /// The lane chosen for the next tick (clock pace only); `None`: keep the lane.
    pending: Option<Lane>,
    paused: bool,
    quit: bool,
}

impl Game {
    /// A new drive from the start distribution (ego in lane 2) with `config.seed`.
    pub fn new(config: PlayConfig) -> Game {
        Game {
            config,
            sim: Simulator::new(config.traffic, config.seed),
            trajectory: Vec::with_capacity(config.steps as usize),
            summary: DriveSummary::new(),
            pending: None,
            paused: false,
            quit: false,
        }
    }

    /// Apply one input; returns the step taken, if the input made the ego move on.
    pub fn handle(&mut self, input: Input) -> Option<Step> {
        if self.is_over() {
            return None;
        }
        let key = match input {
            Input::Redraw => return None,
            Input::Tick => {
                return match self.config.pace {
                    Pace::Clock { .. } if !self.paused => {
                        let lane = self.steering();
                        self.pending = None;
                        Some(self.step(lane))
                    }
                    Pace::Clock { .. } | Pace::StepOnKey => None,
                };
            }
            Input::Key(key) => key,
        };
        let current = self.state().lane();
        let target = match key {
            Key::Pause => {
                self.paused = !self.paused;
                return None;
            }
            Key::Quit => {
                self.quit = true;
                return None;
            }
            _ if self.paused => return None,
            Key::Left => shift(self.steering(), -1),
            Key::Right => shift(self.steering(), 1),
            Key::Jump(lane) => lane,
            Key::Keep => current,
        };
        match self.config.pace {
            Pace::Clock { .. } => {
                self.pending = Some(target);
                None
            }
            // In step-on-key mode arrows move from where the ego is (nothing is pending).
            Pace::StepOnKey => Some(self.step(target)),
        }
    }

    fn step(&mut self, lane: Lane) -> Step {
        let t = u32::try_from(self.trajectory.len()).unwrap_or(u32::MAX);
        let step = Step {
            t,
            state: self.sim.state(),
            action: Action::steer_to(lane),
        };
        self.trajectory.push(step);
        self.summary.record(self.sim.step(step.action));
        step
    }

    /// The state the ego is in now.
    pub fn state(&self) -> State {
        self.sim.state()
    }

    /// The lane the ego steers to at the next step, as the keys pressed so far say.
    pub fn steering(&self) -> Lane {
        self.pending.unwrap_or(self.state().lane())
    }

    /// Every `(t, state, action)` driven so far: what `--record` writes.
    pub fn trajectory(&self) -> &[Step] {
        &self.trajectory
    }

    /// Steps and collisions so far.
    pub fn summary(&self) -> &DriveSummary {
        &self.summary
    }

    /// The configuration the game runs with.
    pub fn config(&self) -> &PlayConfig {
        &self.config
    }

    /// Whether the game is paused.
    pub fn is_paused(&self) -> bool {
        self.paused
    }

    /// Whether the player quit before the last step.
    pub fn quit_early(&self) -> bool {
        self.quit && !self.is_complete()
    }

    /// Whether all the configured steps have been driven.
    pub fn is_complete(&self) -> bool {
        self.trajectory.len() >= self.config.steps as usize
    }

    /// Whether the game takes no more input: all steps driven, or the player quit.
    pub fn is_over(&self) -> bool {
        self.quit || self.is_complete()
    }
}

/// `lane` moved `by` lanes, staying within 0..=4.
fn shift(lane: Lane, by: i8) -> Lane {
    let i = lane.index().saturating_add_signed(by).min(4);
    Lane::from_index(i).unwrap_or(lane)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::crossterm::event::KeyEventState;

    fn clock(steps: u32) -> Game {
        Game::new(PlayConfig {
            steps,
            seed: 3,
            pace: Pace::Clock { hz: 10.0 },
            ..PlayConfig::default()
        })
    }

    fn actions(game: &Game) -> Vec<u8> {
        game.trajectory().iter().map(|s| s.action.index()).collect()
    }

    #[test]
    fn on_the_clock_keys_choose_the_lane_for_the_next_tick() {
        let mut g = clock(5);
        assert_eq!(g.handle(Input::Tick).map(|s| s.action.index()), Some(2)); // no key: keep
        g.handle(Input::Key(Key::Left));
        g.handle(Input::Key(Key::Left)); // two lanes left before the tick
        assert_eq!(g.steering(), Lane::OffRoadLeft);
        assert!(g.trajectory().len() == 1, "keys alone do not step");
        g.handle(Input::Tick);
        g.handle(Input::Key(Key::Left)); // already at the left edge
        g.handle(Input::Tick);
        g.handle(Input::Key(Key::Jump(Lane::Right)));
        g.handle(Input::Key(Key::Keep)); // changed my mind: keep lane 0
        g.handle(Input::Tick);
        g.handle(Input::Key(Key::Right));
        g.handle(Input::Tick);
        assert_eq!(actions(&g), [2, 0, 0, 0, 1]);
        assert!(g.is_complete() && g.is_over() && !g.quit_early());
        assert_eq!(
            g.handle(Input::Tick),
            None,
            "nothing happens after the last step"
        );
        assert_eq!(g.summary().steps(), 5);
    }

    #[test]
    fn the_trajectory_is_the_simulators_drive() {
        let mut g = clock(50);
        let mut sim = Simulator::new(TrafficModel::DEFAULT, 3);
        for t in 0..50u32 {
            if t % 7 == 0 {
                g.handle(Input::Key(Key::Jump(
                    Lane::from_index((t % 5) as u8).unwrap(),
                )));
            }
            let step = g.handle(Input::Tick).unwrap();
            assert_eq!(step.t, t);
            assert_eq!(step.state, sim.state());
            sim.step(step.action);
        }
        assert_eq!(g.state(), sim.state());
    }

    #[test]
    fn pause_stops_the_clock_and_the_keys_and_quit_keeps_what_was_driven() {
        let mut g = clock(100);
        g.handle(Input::Tick);
        g.handle(Input::Key(Key::Pause));
        assert!(g.is_paused());
        assert_eq!(g.handle(Input::Tick), None);
        g.handle(Input::Key(Key::Jump(Lane::Left)));
        assert_eq!(
            g.steering(),
            Lane::Middle,
            "steering keys are ignored while paused"
        );
        g.handle(Input::Key(Key::Pause));
        g.handle(Input::Tick);
        g.handle(Input::Key(Key::Quit));
        assert!(g.quit_early() && g.is_over());
        assert_eq!(g.trajectory().len(), 2);
        assert_eq!(g.handle(Input::Tick), None);
    }

    #[test]
    fn step_on_key_steps_once_per_steering_key_and_ignores_ticks() {
        let mut g = Game::new(PlayConfig {
            steps: 10,
            pace: Pace::StepOnKey,
            ..PlayConfig::default()
        });
        assert_eq!(g.handle(Input::Tick), None);
        g.handle(Input::Key(Key::Right));
        g.handle(Input::Key(Key::Right));
        g.handle(Input::Key(Key::Keep));
        g.handle(Input::Key(Key::Jump(Lane::OffRoadLeft)));
        assert_eq!(actions(&g), [3, 4, 4, 0]);
    }

    fn press(code: KeyCode, modifiers: KeyModifiers) -> Event {
        Event::Key(KeyEvent {
            code,
            modifiers,
            kind: KeyEventKind::Press,
            state: KeyEventState::NONE,
        })
    }

    #[test]
    fn terminal_keys_map_to_game_keys() {
        let none = KeyModifiers::NONE;
        assert_eq!(
            Key::from_event(&press(KeyCode::Left, none)),
            Some(Key::Left)
        );
        assert_eq!(
            Key::from_event(&press(KeyCode::Char('4'), none)),
            Some(Key::Jump(Lane::OffRoadRight))
        );
        assert_eq!(Key::from_event(&press(KeyCode::Char('5'), none)), None);
        assert_eq!(
            Key::from_event(&press(KeyCode::Char('c'), KeyModifiers::CONTROL)),
            Some(Key::Quit)
        );
        assert_eq!(Key::from_event(&press(KeyCode::Char('c'), none)), None);
        let release = Event::Key(KeyEvent {
            kind: KeyEventKind::Release,
            ..KeyEvent::new(KeyCode::Char('q'), none)
        });
        assert_eq!(Key::from_event(&release), None);
        assert_eq!(Key::from_event(&Event::Resize(80, 24)), None);
    }

    #[test]
    fn pace_periods() {
        assert_eq!(
            Pace::Clock { hz: 10.0 }.period(),
            Some(Duration::from_millis(100))
        );
        assert_eq!(Pace::Clock { hz: 0.0 }.period(), None);
        assert_eq!(Pace::Clock { hz: f64::NAN }.period(), None);
        assert_eq!(Pace::StepOnKey.period(), None);
    }
}
