//! The terminal view of the highway, drawn with ratatui on any backend.
//!
//! A [`RoadPane`] draws one ego on the road as the state sees it: five lane columns (the
//! off-road shoulders 0 and 4 shaded with `░`), one row per grid distance from 8 (top) to
//! 0 (level with the ego, bottom row), the other cars `[#]` at their distances, the ego
//! `/^\` in its lane on the bottom row, and `*X*` where the ego is level with a car in its
//! own lane (a collision). [`draw_play`] and [`draw_watch`] lay panes and a status line out
//! for `hwirl play` and `hwirl watch`; they only read the state machines, so tests draw
//! them on ratatui's `TestBackend` and look at the cells.

use hwirl_core::highway::{ARRIVAL, Lane, RoadLane, State};
use ratatui::Frame;
use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Widget};

use crate::tui::play::{Game, Pace};
use crate::tui::watch::Watch;

/// Width of one lane column, in terminal cells.
pub const LANE_WIDTH: u16 = 5;
/// Width of the distance labels left of the lanes.
const GUTTER: u16 = 3;
/// Width of a pane: borders, gutter, five lanes and their six separators.
pub const PANE_WIDTH: u16 = 2 + GUTTER + 5 * (LANE_WIDTH + 1) + 1;
/// Height of a pane: borders, the lane-number header and the rows for distances 8..=0.
pub const PANE_HEIGHT: u16 = 2 + 1 + ARRIVAL as u16 + 1;

/// The ego car.
pub const EGO: &str = "/^\\";
/// Another car.
pub const CAR: &str = "[#]";
/// The ego level with a car in its lane: a collision.
pub const CRASH: &str = "*X*";
/// The fill of the off-road shoulders.
pub const OFF_ROAD: &str = "░";

/// One ego on the highway, as a widget.
#[derive(Debug, Clone)]
pub struct RoadPane<'a> {
    /// The state to draw.
    pub state: State,
    /// The pane's title (top border).
    pub title: &'a str,
    /// A note on the bottom border (e.g. the collision count).
    pub note: String,
}

impl RoadPane<'_> {
    /// The column of the first cell of `lane` inside a pane whose inner area starts at `x`.
    fn lane_x(x: u16, lane: Lane) -> u16 {
        x + GUTTER + u16::from(lane.index()) * (LANE_WIDTH + 1) + 1
    }
}

impl RoadPane<'_> {
    /// The pane as plain text: [`PANE_HEIGHT`] lines of [`PANE_WIDTH`] cells, each ending
    /// in a newline, without colours. The same picture `hwirl watch` draws, for outputs
    /// that are not a terminal (the Python environment's `render_mode="ansi"`).
    ///
    /// ```
    /// use hwirl::tui::RoadPane;
    /// use hwirl::core::highway::{Lane, State};
    ///
    /// let state = State::new(Lane::Middle, [8, 9, 0]).unwrap();
    /// let text = RoadPane { state, title: "LN", note: "0 collisions".into() }.text();
    /// assert!(text.lines().any(|l| l.contains("/^\\")));
    /// assert_eq!(text.lines().count(), usize::from(hwirl::tui::PANE_HEIGHT));
    /// ```
    pub fn text(self) -> String {
        let mut buf = Buffer::empty(Rect::new(0, 0, PANE_WIDTH, PANE_HEIGHT));
        self.render(buf.area, &mut buf);
        let mut text = String::new();
        for y in 0..buf.area.height {
            for x in 0..buf.area.width {
                text.push_str(buf[(x, y)].symbol());
            }
            text.push('\n');
        }
        text
    }
}

/// Write `text` at `(x, y)` if that cell is inside `area`, clipped to the area's width.
fn put(buf: &mut Buffer, area: Rect, x: u16, y: u16, text: &str, style: Style) {
    if x >= area.left() && x < area.right() && y >= area.top() && y < area.bottom() {
        buf.set_stringn(x, y, text, usize::from(area.right() - x), style);
    }
}

impl Widget for RoadPane<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        let block = Block::bordered()
            .title(Line::from(format!(" {} ", self.title)).style(Modifier::BOLD))
            .title_bottom(Line::from(format!(" {} ", self.note)));
        let inner = block.inner(area);
        block.render(area, buf);

        let shoulder = Style::new().fg(Color::Green).bg(Color::Rgb(40, 48, 32));
        let road = Style::new().fg(Color::Gray);
        let car = Style::new().fg(Color::Yellow).add_modifier(Modifier::BOLD);
        let ego = Style::new().fg(Color::Cyan).add_modifier(Modifier::BOLD);
        let crash = Style::new()
            .fg(Color::White)
            .bg(Color::Red)
            .add_modifier(Modifier::BOLD);

        // Header: lane numbers centred over their columns.
        for lane in Lane::ALL {
            let x = RoadPane::lane_x(inner.x, lane) + LANE_WIDTH / 2;
            let label = lane.index().to_string();
            let style = if lane == self.state.lane() { ego } else { road };
            put(buf, inner, x, inner.y, &label, style);
        }
        let glyph_x = |lane| RoadPane::lane_x(inner.x, lane) + (LANE_WIDTH - 3) / 2;
        for d in (0..=ARRIVAL).rev() {
            let y = inner.y + 1 + u16::from(ARRIVAL - d);
            put(buf, inner, inner.x, y, &format!("{d:>2}"), road);
            for lane in Lane::ALL {
                let x = RoadPane::lane_x(inner.x, lane);
                if lane.is_off_road() {
                    let fill = OFF_ROAD.repeat(usize::from(LANE_WIDTH));
                    put(buf, inner, x, y, &fill, shoulder);
                }
                // Road edges solid, lane markings dashed.
                let sep = match lane {
                    Lane::Left | Lane::OffRoadRight => "│",
                    Lane::Middle | Lane::Right => "┊",
                    Lane::OffRoadLeft => " ",
                };
                put(buf, inner, x - 1, y, sep, road);
            }
            let right_edge = RoadPane::lane_x(inner.x, Lane::OffRoadRight) + LANE_WIDTH;
            put(buf, inner, right_edge, y, " ", road);
            for k in RoadLane::ALL {
                if self.state.distance(k) == d {
                    put(buf, inner, glyph_x(k.lane()), y, CAR, car);
                }
            }
        }
        let ego_y = inner.y + 1 + u16::from(ARRIVAL);
        let (glyph, style) = if self.state.is_collision() {
            (CRASH, crash)
        } else {
            (EGO, ego)
        };
        put(buf, inner, glyph_x(self.state.lane()), ego_y, glyph, style);
    }
}

/// The status lines under the panes: what is happening and which keys do what.
fn status(frame: &mut Frame, area: Rect, line: String, keys: &str) {
    let [top, bottom] =
        Layout::vertical([Constraint::Length(1), Constraint::Length(1)]).areas(area);
    frame.render_widget(Paragraph::new(line).style(Modifier::BOLD), top);
    frame.render_widget(Paragraph::new(keys).style(Color::DarkGray), bottom);
}

/// Draw `hwirl play`: the ego's pane and the status line (tick, collisions, lane, seed).
pub fn draw_play(frame: &mut Frame, game: &Game) {
    let [pane, rest] =
        Layout::vertical([Constraint::Length(PANE_HEIGHT), Constraint::Min(0)]).areas(frame.area());
    let [pane, _] =
        Layout::horizontal([Constraint::Length(PANE_WIDTH), Constraint::Min(0)]).areas(pane);
    let state = game.state();
    let config = game.config();
    frame.render_widget(
        RoadPane {
            state,
            title: "hwirl play",
            note: format!("{} collisions", game.summary().collisions()),
        },
        pane,
    );
    let pace = match config.pace {
        Pace::Clock { hz } => format!("{hz} Hz"),
        Pace::StepOnKey => "step on key".to_owned(),
    };
    let mut line = format!(
        "tick {}/{}  collisions {}  lane {}  seed {}  {pace}",
        game.trajectory().len(),
        config.steps,
        game.summary().collisions(),
        state.lane(),
        config.seed,
    );
    if game.steering() != state.lane() {
        line.push_str(&format!("  steering to {}", game.steering()));
    }
    if game.is_paused() {
        line.push_str("  PAUSED");
    }
    if game.is_complete() {
        line.push_str("  done");
    }
    status(
        frame,
        rest,
        line,
        "←/→ one lane  0-4 jump to lane  space keep lane  p pause  q quit",
    );
}

/// Draw `hwirl watch`: one pane per track side by side on the same traffic, and the
/// status line (tick, traffic, running similarity of two tracks).
pub fn draw_watch(frame: &mut Frame, watch: &Watch) {
    let [panes, rest] =
        Layout::vertical([Constraint::Length(PANE_HEIGHT), Constraint::Min(0)]).areas(frame.area());
    let mut columns: Vec<Constraint> = watch
        .tracks()
        .iter()
        .map(|_| Constraint::Length(PANE_WIDTH))
        .collect();
    columns.push(Constraint::Min(0));
    let areas = Layout::horizontal(columns).split(panes);
    let t = watch.frame();
    for (i, (track, &area)) in watch.tracks().iter().zip(areas.iter()).enumerate() {
        if let Some(&state) = track.states.get(t) {
            let pane = RoadPane {
                state,
                title: &track.name,
                note: format!("{} collisions", watch.collisions(i)),
            };
            frame.render_widget(pane, area);
        }
    }
    let mut line = format!("tick {t}/{}  {}", watch.last_frame(), watch.origin());
    if let Some(a) = watch.agreement() {
        line.push_str(&format!("  similarity {a}"));
    }
    if watch.is_paused() {
        line.push_str("  PAUSED");
    } else if watch.is_finished() {
        line.push_str("  finished");
    }
    status(frame, rest, line, "p pause  ←/→ one frame (paused)  q quit");
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn the_play_view_draws_the_ego_and_the_tick() {
        use ratatui::{Terminal, backend::TestBackend};

        let mut terminal = Terminal::new(TestBackend::new(80, 16)).unwrap();
        let game = Game::new(PlayConfig::default());
        terminal.draw(|f| draw_play(f, &game)).unwrap();
        let text: String = terminal
            .backend()
            .buffer()
            .content()
            .iter()
            .map(|c| c.symbol())
            .collect();
        assert!(text.contains("/^\\") && text.contains("tick 0/1200"));
    }
    use crate::demo::side_by_side::drive_through;
    use crate::demo::source::PolicySource;
    use crate::tui::play::{Input, Key, PlayConfig};
    use hwirl_core::highway::TrafficModel;
    use hwirl_core::style::Style;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    /// The frame as lines of text.
    pub(crate) fn lines(buf: &Buffer) -> Vec<String> {
        (0..buf.area.height)
            .map(|y| (0..buf.area.width).map(|x| buf[(x, y)].symbol()).collect())
            .collect()
    }

    /// Column (in cells) where `needle` starts in `line`.
    fn column(line: &str, needle: &str) -> Option<usize> {
        line.find(needle).map(|b| line[..b].chars().count())
    }

    /// The lane whose number in the header row sits over the middle of `glyph` on the
    /// ego row: found from the drawing alone, not from the layout constants.
    pub(crate) fn drawn_ego_lane(buf: &Buffer, glyph: &str) -> Option<u8> {
        let text = lines(buf);
        let ego_row = text.iter().find(|l| l.contains(glyph))?;
        let middle = column(ego_row, glyph)? + 1;
        let header = text
            .iter()
            .find(|l| l.contains("0     1     2     3     4"))?;
        let digit = header.chars().nth(middle)?;
        digit.to_digit(10).map(|d| d as u8)
    }

    #[test]
    fn play_frame_shows_the_ego_in_its_lane_and_the_status() {
        let mut terminal = Terminal::new(TestBackend::new(80, 16)).unwrap();
        let mut game = Game::new(PlayConfig {
            steps: 20,
            seed: 3,
            ..PlayConfig::default()
        });
        terminal.draw(|f| draw_play(f, &game)).unwrap();
        assert_eq!(drawn_ego_lane(terminal.backend().buffer(), EGO), Some(2));
        for (key, lane) in [
            (Key::Left, 1),
            (Key::Jump(Lane::OffRoadRight), 4),
            (Key::Left, 3),
        ] {
            game.handle(Input::Key(key));
            game.handle(Input::Tick);
            terminal.draw(|f| draw_play(f, &game)).unwrap();
            let buf = terminal.backend().buffer();
            let glyph = if game.state().is_collision() {
                CRASH
            } else {
                EGO
            };
            assert_eq!(drawn_ego_lane(buf, glyph), Some(lane));
            let text = lines(buf).join("\n");
            assert!(text.contains(&format!("lane {lane}  seed 3")), "{text}");
        }
        let text = lines(terminal.backend().buffer()).join("\n");
        assert!(text.contains("tick 3/20  collisions "), "{text}");
    }

    #[test]
    fn off_road_lanes_are_shaded_and_cars_are_at_their_distances() {
        let state = State::new(Lane::Middle, [8, 9, 0]).unwrap();
        let mut buf = Buffer::empty(Rect::new(0, 0, PANE_WIDTH, PANE_HEIGHT));
        RoadPane {
            state,
            title: "t",
            note: String::new(),
        }
        .render(buf.area, &mut buf);
        let text = lines(&buf);
        // Row 2 (border, header, then d = 8): the lane 1 car; last inner row: d = 0.
        assert!(text[2].starts_with("│ 8  ░░░░░│ [#] ┊"), "{}", text[2]);
        let level = &text[usize::from(PANE_HEIGHT) - 2];
        assert!(
            level.starts_with("│ 0  ░░░░░│     ┊ /^\\ ┊ [#] │░░░░░ │"),
            "{level}"
        );
        // No car in lane 2 (distance 9: none in sight).
        assert_eq!(text.iter().filter(|l| l.contains("[#]")).count(), 2);
        // Every distance row shades both shoulders.
        assert_eq!(
            text.iter()
                .filter(|l| l.matches("░░░░░").count() == 2)
                .count(),
            9
        );
    }

    #[test]
    fn text_is_the_drawn_pane_line_by_line() {
        let state = State::new(Lane::Middle, [8, 9, 0]).unwrap();
        let pane = RoadPane {
            state,
            title: "t",
            note: "2 collisions".into(),
        };
        let mut buf = Buffer::empty(Rect::new(0, 0, PANE_WIDTH, PANE_HEIGHT));
        pane.clone().render(buf.area, &mut buf);
        let text = pane.text();
        assert_eq!(text, lines(&buf).join("\n") + "\n");
        assert!(text.contains(" 2 collisions "), "{text}");
        assert!(
            text.lines()
                .all(|l| l.chars().count() == usize::from(PANE_WIDTH))
        );
    }

    #[test]
    fn a_collision_is_drawn_as_a_crash() {
        let state = State::new(Lane::Right, [9, 9, 0]).unwrap();
        let mut buf = Buffer::empty(Rect::new(0, 0, PANE_WIDTH, PANE_HEIGHT));
        RoadPane {
            state,
            title: "t",
            note: String::new(),
        }
        .render(buf.area, &mut buf);
        assert_eq!(drawn_ego_lane(&buf, CRASH), Some(3));
        assert!(!lines(&buf).join("").contains(EGO));
    }

    #[test]
    fn watch_frame_shows_two_panes_and_the_similarity() {
        let drivers = [Style::LOA, Style::LA].map(|s| PolicySource::Style(s).load().unwrap());
        let (traffic, tracks) = drive_through(&drivers, &TrafficModel::DEFAULT, 1, 30).unwrap();
        let mut watch = Watch::new(tracks, traffic.origin);
        for _ in 0..4 {
            watch.handle(Input::Tick);
        }
        let mut terminal = Terminal::new(TestBackend::new(80, 16)).unwrap();
        terminal.draw(|f| draw_watch(f, &watch)).unwrap();
        let text = lines(terminal.backend().buffer());
        let ego_row = text.iter().find(|l| l.contains(EGO)).unwrap();
        assert_eq!(
            ego_row.matches(EGO).count() + ego_row.matches(CRASH).count(),
            2
        );
        assert!(
            text[0].contains(" LOA ") && text[0].contains(" LA "),
            "{}",
            text[0]
        );
        let all = text.join("\n");
        assert!(
            all.contains("tick 4/30  seed 1  similarity 0.0% (0/4)"),
            "{all}"
        );
    }

    #[test]
    fn tiny_terminals_are_clipped_not_a_panic() {
        let game = Game::new(PlayConfig::default());
        for (w, h) in [(1, 1), (10, 3), (40, 5)] {
            let mut terminal = Terminal::new(TestBackend::new(w, h)).unwrap();
            terminal.draw(|f| draw_play(f, &game)).unwrap();
        }
    }
}
