//! `skyloop monitor`: a live terminal dashboard of one vehicle, from its gateway's telemetry.

use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

use clap::Args;
use ratatui::Frame;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyModifiers};
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Style, Stylize};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Row, Table};
use skyloop_types::convert::{euler_zyx, quat};
use skyloop_types::topics::*;
use skyloop_types::{ActuatorCommand, ControllerStatus, Reference, VehicleState, flags};
use skyloop_zenoh_bridge::gateway::health::Health;
use skyloop_zenoh_bridge::gateway::station::{self, Station};

use crate::remote::Connection;

/// Redraws per second.
const REFRESH: Duration = Duration::from_millis(100);
/// Arrival rates are counted over this window.
const RATE_WINDOW: Duration = Duration::from_secs(2);
/// A topic silent for longer than this shows as stale.
const STALE_AFTER: Duration = Duration::from_millis(500);

#[derive(Args)]
pub struct MonitorArgs {
    #[command(flatten)]
    connection: Connection,
    /// Print one text snapshot after this many seconds of telemetry and exit (for scripts and
    /// terminals without a TTY), instead of the live dashboard.
    #[arg(long, value_name = "S")]
    snapshot: Option<f64>,
}

/// Arrival times of one topic.
#[derive(Default)]
struct Arrivals(VecDeque<Instant>);

impl Arrivals {
    fn add(&mut self, now: Instant) {
        self.0.push_back(now);
        while self.0.front().is_some_and(|t| now - *t > RATE_WINDOW) {
            self.0.pop_front();
        }
    }

    fn rate_hz(&self, now: Instant) -> f64 {
        self.0.iter().filter(|t| now - **t <= RATE_WINDOW).count() as f64
            / RATE_WINDOW.as_secs_f64()
    }

    fn age(&self, now: Instant) -> Option<Duration> {
        self.0.back().map(|t| now - *t)
    }
}

/// The latest of everything, as the dashboard shows it.
#[derive(Default)]
struct Dashboard {
    state: Option<VehicleState>,
    reference: Option<Reference>,
    status: Option<ControllerStatus>,
    actuator: Option<ActuatorCommand>,
    health: Option<Health>,
    arrivals: BTreeMap<&'static str, Arrivals>,
    undecodable: u64,
}

const TOPICS: [&str; 5] = [
    STATE.name(),
    REFERENCE.name(),
    CONTROLLER_STATUS.name(),
    ACTUATOR.name(),
    HEALTH,
];

impl Dashboard {
    fn take(&mut self, topic: &'static str, sample: &zenoh::sample::Sample, now: Instant) {
        let ok = match topic {
            t if t == STATE.name() => station::decode(sample)
                .map(|s| self.state = Some(s))
                .is_ok(),
            t if t == REFERENCE.name() => station::decode(sample)
                .map(|s| self.reference = Some(s))
                .is_ok(),
            t if t == CONTROLLER_STATUS.name() => station::decode(sample)
                .map(|s| self.status = Some(s))
                .is_ok(),
            t if t == ACTUATOR.name() => station::decode(sample)
                .map(|s| self.actuator = Some(s))
                .is_ok(),
            HEALTH => station::decode(sample)
                .map(|s| self.health = Some(s))
                .is_ok(),
            _ => false,
        };
        if ok {
            self.arrivals.entry(topic).or_default().add(now);
        } else {
            self.undecodable += 1;
        }
    }

    fn draw(&self, f: &mut Frame, vehicle: &str, now: Instant) {
        let rows = Layout::vertical([
            Constraint::Length(8),
            Constraint::Length(7),
            Constraint::Min(6),
        ])
        .split(f.area());
        let top = Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)])
            .split(rows[0]);
        let mid = Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)])
            .split(rows[1]);
        let bottom = Layout::horizontal([Constraint::Percentage(40), Constraint::Percentage(60)])
            .split(rows[2]);
        f.render_widget(self.vehicle_panel(vehicle), top[0]);
        f.render_widget(self.tracking_panel(), top[1]);
        f.render_widget(self.estimates_panel(), mid[0]);
        f.render_widget(self.command_panel(), mid[1]);
        f.render_widget(self.rates_panel(now), bottom[0]);
        f.render_widget(self.health_panel(), bottom[1]);
    }

    fn vehicle_panel(&self, vehicle: &str) -> Paragraph<'static> {
        let lines = match &self.state {
            None => vec![Line::from("waiting for state…")],
            Some(s) => {
                let e = euler_zyx(&quat(s.q)).map(f64::to_degrees);
                let mut flags_text = Vec::new();
                for (bit, name) in [
                    (flags::ON_GROUND, "on ground"),
                    (flags::STALE_INPUT, "STALE INPUT"),
                    (flags::FAILSAFE, "FAILSAFE"),
                    (flags::END, "ended"),
                ] {
                    if s.header.flags & bit != 0 {
                        flags_text.push(name);
                    }
                }
                vec![
                    Line::from(format!(
                        "t        {:9.3} s   seq {}",
                        s.header.t_sim_ns as f64 * 1e-9,
                        s.header.seq
                    )),
                    Line::from(format!("position {}", vec_text(s.p, "m"))),
                    Line::from(format!("velocity {}", vec_text(s.v, "m/s"))),
                    Line::from(format!(
                        "attitude roll {:7.2}° pitch {:7.2}° yaw {:7.2}°",
                        e[0], e[1], e[2]
                    )),
                    Line::from(format!("body rate {}", vec_text(s.omega, "rad/s"))),
                    Line::from(if flags_text.is_empty() {
                        "flags    ok".to_string()
                    } else {
                        format!("flags    {}", flags_text.join(", "))
                    }),
                ]
            }
        };
        Paragraph::new(lines).block(Block::bordered().title(format!(" {vehicle} ")))
    }

    fn tracking_panel(&self) -> Paragraph<'static> {
        let mut lines = Vec::new();
        if let Some(r) = &self.reference {
            lines.push(Line::from(format!("reference {}", vec_text(r.p, "m"))));
            lines.push(Line::from(format!("ref. vel. {}", vec_text(r.v, "m/s"))));
            if r.header.flags & flags::DISARMED != 0 {
                lines.push(Line::from("DISARMED").fg(Color::Yellow));
            }
        }
        if let Some(st) = &self.status {
            let e = st.position_error;
            let norm = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
            lines.push(Line::from(format!("error     {}", vec_text(e, "m"))));
            lines.push(Line::from(format!("|error|   {norm:8.4} m")).bold());
            lines.push(Line::from(format!(
                "attitude error q̃_v {}",
                vec_text(st.attitude_error, "")
            )));
        }
        if lines.is_empty() {
            lines.push(Line::from("waiting for reference and controller status…"));
        }
        Paragraph::new(lines).block(Block::bordered().title(" tracking "))
    }

    fn estimates_panel(&self) -> Paragraph<'static> {
        let lines = match &self.status {
            None => vec![Line::from("waiting for controller status…")],
            Some(st) => vec![
                Line::from("I&I disturbance estimates"),
                Line::from(format!("Δ̂_T {}", vec_text(st.delta_t_hat, "m/s²"))),
                Line::from(format!("Δ̂_R {}", vec_text(st.delta_r_hat, "N·m"))),
                Line::from(format!("s   {}", vec_text(st.sliding_surface, ""))),
            ],
        };
        Paragraph::new(lines).block(Block::bordered().title(" estimates "))
    }

    fn command_panel(&self) -> Paragraph<'static> {
        let lines = match &self.actuator {
            None => vec![Line::from("waiting for actuator…")],
            Some(a) => vec![
                Line::from(format!("thrust {:8.4} N", a.thrust)),
                Line::from(format!("torque {}", vec_text(a.torque, "N·m"))),
            ],
        };
        Paragraph::new(lines).block(Block::bordered().title(" actuator "))
    }

    fn rates_panel(&self, now: Instant) -> Table<'static> {
        let rows = TOPICS.iter().map(|t| {
            let a = self.arrivals.get(t);
            let rate = a.map_or(0.0, |a| a.rate_hz(now));
            let age = a.and_then(|a| a.age(now));
            let stale = age.is_none_or(|d| d > STALE_AFTER);
            let age_text = age.map_or("never".to_string(), |d| {
                format!("{:.0} ms", d.as_secs_f64() * 1e3)
            });
            Row::new(vec![t.to_string(), format!("{rate:6.1} Hz"), age_text]).style(if stale {
                Style::new().fg(Color::Red)
            } else {
                Style::new()
            })
        });
        Table::new(
            rows,
            [
                Constraint::Length(18),
                Constraint::Length(10),
                Constraint::Length(10),
            ],
        )
        .header(Row::new(vec!["topic", "rate", "last"]).bold())
        .block(Block::bordered().title(format!(" rates (undecodable {}) ", self.undecodable)))
    }

    fn health_panel(&self) -> Table<'static> {
        let (rows, title): (Vec<Row>, String) = match &self.health {
            None => (
                vec![Row::new(vec!["waiting for health…".to_string()])],
                " link health ".into(),
            ),
            Some(h) => {
                let rows = h
                    .nodes
                    .iter()
                    .map(|n| {
                        let state = ["starting", "running", "failsafe", "stopping"]
                            .get(n.state as usize)
                            .copied()
                            .unwrap_or("?");
                        let style = if n.age_ms > 500.0 || n.state == 2 {
                            Style::new().fg(Color::Red)
                        } else {
                            Style::new()
                        };
                        Row::new(vec![
                            n.name.clone(),
                            n.pid.to_string(),
                            state.to_string(),
                            n.ticks.to_string(),
                            format!("{:.0} ms", n.age_ms),
                        ])
                        .style(style)
                    })
                    .collect();
                let l = &h.link;
                let title = format!(
                    " link: {} published, {} rate-limited, commands {} ok / {} refused / {} over the rate limit, stations [{}]{} ",
                    l.published,
                    l.rate_limited,
                    l.commands_accepted,
                    l.commands_rejected,
                    l.commands_rate_limited,
                    l.stations.join(", "),
                    l.commanding
                        .as_ref()
                        .map_or(String::new(), |c| format!(", commanding: {c}"))
                );
                (rows, title)
            }
        };
        Table::new(
            rows,
            [
                Constraint::Length(10),
                Constraint::Length(8),
                Constraint::Length(9),
                Constraint::Length(8),
                Constraint::Length(8),
            ],
        )
        .header(Row::new(vec!["node", "pid", "state", "ticks", "age"]).bold())
        .block(Block::bordered().title(title))
    }
}

fn vec_text(v: [f64; 3], unit: &str) -> String {
    format!("{:9.4} {:9.4} {:9.4} {unit}", v[0], v[1], v[2])
}

/// Subscribes to the dashboard's topics and keeps `dash` current.
struct Feeds(
    Vec<(
        &'static str,
        zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    )>,
);

impl Feeds {
    fn new(station: &Station) -> anyhow::Result<Self> {
        Ok(Self(
            TOPICS
                .iter()
                .map(|t| station.subscribe(t).map(|s| (*t, s)))
                .collect::<anyhow::Result<_>>()?,
        ))
    }

    fn drain(&self, dash: &mut Dashboard) {
        let now = Instant::now();
        for (topic, sub) in &self.0 {
            while let Ok(Some(sample)) = sub.try_recv() {
                dash.take(topic, &sample, now);
            }
        }
    }
}

pub fn monitor(a: MonitorArgs) -> anyhow::Result<()> {
    let station = a.connection.open("skyloop-monitor")?;
    let feeds = Feeds::new(&station)?;
    let mut dash = Dashboard::default();
    if let Some(seconds) = a.snapshot {
        let until = Instant::now() + Duration::from_secs_f64(seconds.max(0.0));
        while Instant::now() < until {
            feeds.drain(&mut dash);
            std::thread::sleep(Duration::from_millis(10));
        }
        feeds.drain(&mut dash);
        print!("{}", snapshot(&dash, &a.connection.vehicle, 110, 28)?);
        return Ok(());
    }
    let mut terminal = ratatui::try_init().map_err(|e| {
        anyhow::anyhow!("opening the terminal (try --snapshot S without a TTY): {e}")
    })?;
    let result = (|| -> anyhow::Result<()> {
        loop {
            feeds.drain(&mut dash);
            terminal.draw(|f| dash.draw(f, &a.connection.vehicle, Instant::now()))?;
            if event::poll(REFRESH)?
                && let Event::Key(k) = event::read()?
                && (k.code == KeyCode::Char('q')
                    || k.code == KeyCode::Esc
                    || (k.code == KeyCode::Char('c')
                        && k.modifiers.contains(KeyModifiers::CONTROL)))
            {
                return Ok(());
            }
        }
    })();
    ratatui::restore();
    result
}

/// The dashboard rendered into a `width` × `height` text buffer.
fn snapshot(dash: &Dashboard, vehicle: &str, width: u16, height: u16) -> anyhow::Result<String> {
    let mut t = ratatui::Terminal::new(ratatui::backend::TestBackend::new(width, height))?;
    t.draw(|f| dash.draw(f, vehicle, Instant::now()))?;
    let buf = t.backend().buffer();
    let mut out = String::new();
    for y in 0..height {
        for x in 0..width {
            out.push_str(buf[(x, y)].symbol());
        }
        out.push('\n');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dashboard_shows_what_it_got() {
        let mut dash = Dashboard::default();
        let empty = snapshot(&dash, "uav7", 110, 28).unwrap();
        assert!(
            empty.contains("uav7") && empty.contains("waiting for state"),
            "{empty}"
        );
        let mut s = VehicleState {
            p: [1.5, -2.25, 3.0],
            q: [1.0, 0.0, 0.0, 0.0],
            ..Default::default()
        };
        s.header.flags = flags::VALID | flags::FAILSAFE;
        dash.state = Some(s);
        dash.status = Some(ControllerStatus {
            position_error: [0.3, 0.0, 0.4],
            delta_t_hat: [0.125, 0.0, 0.0],
            ..Default::default()
        });
        let text = snapshot(&dash, "uav7", 110, 28).unwrap();
        for want in ["1.5000", "-2.2500", "FAILSAFE", "0.5000 m", "0.1250", "Δ̂_T"] {
            assert!(text.contains(want), "missing {want:?} in\n{text}");
        }
    }
}
