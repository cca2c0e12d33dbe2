//! What the suite prints and writes: the table, the transport ratios, throughput, the aims
//! met or missed, the conditions of the run; as `latency.md`, `latency.json` and one
//! percentile figure (SVG and PNG) per group.

mod aims;

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;

use super::chain::Transport;
use super::floor::size_label;
use super::graph::{Lockstep, PythonLaw, TICK};
use super::monte_carlo::MonteCarlo;
use super::remote::Floods;
use super::rt::RtStatus;
use super::{BenchOptions, Case, Group, Plan};
use skyloop_runtime::stats::Distribution;

use aims::{aims, flood_aims, lockstep_aims};

/// The machine when a run starts and ends.
#[derive(Debug, Clone, Serialize)]
pub struct Conditions {
    pub cpus: usize,
    pub cpu_model: String,
    pub kernel: String,
    pub clocksource: String,
    /// `/proc/loadavg`: 1, 5 and 15 min load averages, runnable/total tasks.
    pub load_average: String,
    pub unix_time_s: u64,
    /// The `cpu` line of `/proc/stat` (jiffies: user, nice, system, idle, iowait, irq,
    /// softirq, steal), for the share of the run that others took.
    #[serde(skip)]
    cpu_jiffies: Vec<u64>,
}

/// What the machine did between two [`Conditions`], % of all CPU time.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Contention {
    /// Time the CPUs were busy (anyone: the bench, other users, the kernel).
    pub busy_percent: f64,
    /// Time the hypervisor ran something else on our virtual CPUs (`steal`).
    pub steal_percent: f64,
}

impl Contention {
    fn between(a: &Conditions, b: &Conditions) -> Option<Self> {
        let d: Vec<f64> = a
            .cpu_jiffies
            .iter()
            .zip(&b.cpu_jiffies)
            .map(|(x, y)| y.saturating_sub(*x) as f64)
            .collect();
        let total: f64 = d.iter().sum();
        (d.len() >= 8 && total > 0.0).then(|| Self {
            busy_percent: 100.0 * (total - d[3] - d[4] - d[7]) / total,
            steal_percent: 100.0 * d[7] / total,
        })
    }
}

fn read_trimmed(path: &str) -> String {
    std::fs::read_to_string(path)
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}

impl Conditions {
    pub fn now(plan: &Plan) -> Self {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let cpu_model = cpuinfo
            .lines()
            .find_map(|l| {
                l.strip_prefix("model name")
                    .and_then(|r| r.split(':').nth(1))
            })
            .unwrap_or("unknown")
            .trim()
            .to_string();
        Self {
            cpus: plan.cpus,
            cpu_model,
            kernel: read_trimmed("/proc/sys/kernel/osrelease"),
            clocksource: read_trimmed(
                "/sys/devices/system/clocksource/clocksource0/current_clocksource",
            ),
            load_average: read_trimmed("/proc/loadavg"),
            unix_time_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            cpu_jiffies: std::fs::read_to_string("/proc/stat")
                .unwrap_or_default()
                .lines()
                .next()
                .map(|l| {
                    l.split_whitespace()
                        .skip(1)
                        .filter_map(|x| x.parse().ok())
                        .collect()
                })
                .unwrap_or_default(),
        }
    }
}

/// What the steps produced.
#[derive(Default)]
pub struct Results {
    pub cases: Vec<Case>,
    pub lockstep: Option<Lockstep>,
    pub python_law: Option<PythonLaw>,
    pub monte_carlo: Option<MonteCarlo>,
    pub floods: Vec<Floods>,
}

/// A table row.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub group: String,
    pub under_load: bool,
    #[serde(flatten)]
    pub latency: Distribution,
}

/// A transport's quantile over iceoryx2's, for one series of the chain.
#[derive(Debug, Clone, Serialize)]
pub struct Ratio {
    pub series: String,
    pub under_load: bool,
    pub transport: String,
    pub p50: Option<f64>,
    pub p99: Option<f64>,
}

/// One aim of issue 6 on this machine.
#[derive(Debug, Clone, Serialize)]
pub struct Aim {
    pub aim: String,
    pub measured: String,
    /// None when the case did not run.
    pub met: Option<bool>,
    pub verdict: String,
}

#[derive(Serialize)]
pub struct Report {
    pub options: BenchOptions,
    pub before: Conditions,
    pub after: Conditions,
    pub contention: Option<Contention>,
    pub rt: Vec<RtStatus>,
    pub cases: Vec<Row>,
    pub ratios: Vec<Ratio>,
    pub lockstep: Option<Lockstep>,
    /// The PID flown by the lockstep graph with its position law built in and in Python.
    pub python_law: Option<PythonLaw>,
    /// The lockstep tick's p50 over three 64-byte WaitSet hops of the floor, both measured in
    /// this run: a tick is three hops (state → position → attitude → plant), so 1 is the floor.
    pub tick_over_three_floor_hops: Option<f64>,
    pub monte_carlo: Option<MonteCarlo>,
    /// Floods of commands over each secure transport (case 6).
    pub floods: Vec<Floods>,
    pub aims: Vec<Aim>,
    #[serde(skip)]
    measured: Vec<Case>,
}

fn find<'a>(
    rows: &'a [Row],
    group: Group,
    name: &str,
    under_load: bool,
) -> Option<&'a Distribution> {
    rows.iter()
        .find(|r| r.group == group.title() && r.latency.name == name && r.under_load == under_load)
        .map(|r| &r.latency)
}

fn ratios(rows: &[Row]) -> Vec<Ratio> {
    let div =
        |a: Option<f64>, b: Option<f64>| a.zip(b).filter(|(_, b)| *b > 0.0).map(|(a, b)| a / b);
    let mut out = Vec::new();
    for under_load in [false, true] {
        for series in super::chain::SERIES {
            let Some(base) = find(rows, Group::Chain(Transport::Iceoryx2), series, under_load)
            else {
                continue;
            };
            for t in [Transport::ZenohTcp, Transport::Udp] {
                if let Some(d) = find(rows, Group::Chain(t), series, under_load) {
                    out.push(Ratio {
                        series: series.into(),
                        under_load,
                        transport: t.name().into(),
                        p50: div(d.p50_us, base.p50_us),
                        p99: div(d.p99_us, base.p99_us),
                    });
                }
            }
        }
    }
    out
}

impl Report {
    pub fn new(plan: &Plan, before: Conditions, results: Results) -> Self {
        let cases: Vec<Row> = results
            .cases
            .iter()
            .map(|c| Row {
                group: c.group.title(),
                under_load: c.under_load,
                latency: c.latency.summary(&c.name),
            })
            .collect();
        let ratios = ratios(&cases);
        let mut aims = aims(&cases, &ratios, plan.opts.soak_s);
        let tick = find(&cases, Group::Lockstep, TICK, false).and_then(|d| d.p50_us);
        let hop = find(&cases, Group::FloorWaitSet, &size_label(64), false).and_then(|d| d.p50_us);
        let tick_over_three_floor_hops = tick.zip(hop).map(|(t, h)| t / (3.0 * h));
        aims.extend(lockstep_aims(
            results.lockstep.as_ref(),
            tick_over_three_floor_hops,
        ));
        aims.extend(flood_aims(&results.floods));
        let after = Conditions::now(plan);
        Self {
            options: plan.opts.clone(),
            contention: Contention::between(&before, &after),
            before,
            after,
            rt: plan.rt.borrow().clone(),
            cases,
            ratios,
            lockstep: results.lockstep,
            python_law: results.python_law,
            tick_over_three_floor_hops,
            monte_carlo: results.monte_carlo,
            floods: results.floods,
            aims,
            measured: results.cases,
        }
    }

    /// Writes `latency.md`, `latency.json` and the figures into `dir`; returns the figures.
    pub fn write(&self, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        std::fs::write(dir.join("latency.md"), self.markdown())?;
        std::fs::write(
            dir.join("latency.json"),
            serde_json::to_string_pretty(self)?,
        )?;
        self.figures(dir)
    }

    /// One percentile figure per group and load.
    fn figures(&self, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
        let mut written = Vec::new();
        let mut groups: Vec<Group> = Vec::new();
        for c in &self.measured {
            if !groups.contains(&c.group) {
                groups.push(c.group);
            }
        }
        for group in groups {
            for under_load in [false, true] {
                let series: Vec<(&str, Vec<(f64, f64)>)> = self
                    .measured
                    .iter()
                    .filter(|c| {
                        c.group == group && c.under_load == under_load && c.latency.count() > 0
                    })
                    .map(|c| (c.name.as_str(), c.latency.percentile_curve()))
                    .collect();
                if series.is_empty() {
                    continue;
                }
                let (stem, title) = match under_load {
                    false => (group.stem().to_string(), group.title()),
                    true => (
                        format!("{}-under-load", group.stem()),
                        format!("{}, CPU hog on the last CPU", group.title()),
                    ),
                };
                written.extend(skyloop_eval::figures::line_plot(
                    &dir.join(stem),
                    &title,
                    "percentile (nines: 1 = p90, 2 = p99, 3 = p99.9)",
                    "latency, log10 µs (0 = 1 µs, 1 = 10 µs, 2 = 100 µs)",
                    None,
                    &series,
                )?);
            }
        }
        Ok(written)
    }

    pub fn markdown(&self) -> String {
        let c = &self.before;
        let contention = self.contention.map_or(String::new(), |x| format!("; CPUs busy {:.0} % of the run (the bench included), {:.1} % stolen by the hypervisor", x.busy_percent, x.steal_percent));
        let mut s = format!(
            "## Conditions\n\n{} CPUs ({}), Linux {}, clocksource {}; load average {} at the start, {} at the end{contention}; {}.\n\n",
            c.cpus,
            c.cpu_model,
            c.kernel,
            c.clocksource,
            first_word(&c.load_average),
            first_word(&self.after.load_average),
            self.rt_summary()
        );
        s += "## Latency, µs\n\nOne way, from CLOCK_MONOTONIC stamps in the sample headers, in HDR histograms (3 significant digits). ";
        s += "*dropped*: samples (ticks) of the measured range that never arrived.\n\n";
        s += "| group | case | load | count | dropped | p50 | p90 | p99 | p99.9 | max |\n|---|---|---|---|---|---|---|---|---|---|\n";
        for r in &self.cases {
            let d = &r.latency;
            s += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                r.group,
                d.name,
                if r.under_load { "CPU hog" } else { "idle" },
                d.count,
                d.dropped,
                us(d.p50_us),
                us(d.p90_us),
                us(d.p99_us),
                us(d.p999_us),
                us(d.max_us)
            );
        }
        if !self.ratios.is_empty() {
            s += "\n## The same chain on other transports: ratio to iceoryx2\n\n";
            s += "Three processes (plant → position → attitude → plant) relay `VehicleState`, `AttitudeSetpoint` and `ActuatorCommand` at 1 kHz, computing nothing. ";
            s += "Zenoh: peer sessions over TCP on 127.0.0.1, scouting off, `express` publishers, postcard; UDP: one loopback socket per process, postcard.\n\n";
            s += "| series | load | transport | p50 × | p99 × |\n|---|---|---|---|---|\n";
            for r in &self.ratios {
                s += &format!(
                    "| {} | {} | {} | {} | {} |\n",
                    r.series,
                    if r.under_load { "CPU hog" } else { "idle" },
                    r.transport,
                    times(r.p50),
                    times(r.p99)
                );
            }
        }
        if self.lockstep.is_some() || self.monte_carlo.is_some() {
            s += "\n## Throughput\n\n| run | wall s | real-time factor |\n|---|---|---|\n";
        }
        if let Some(l) = &self.lockstep {
            s += &format!(
                "| in-process, {} s simulated | {:.2} | {:.0}× |\n",
                l.sim_s, l.in_process_wall_s, l.in_process_rtf
            );
            s += &format!(
                "| lockstep graph (6 processes) | {:.2} | {:.1}× ({:.1} % of in-process) |\n",
                l.graph_wall_s,
                l.graph_rtf,
                100.0 * l.graph_rtf / l.in_process_rtf
            );
            s += &format!(
                "\nLockstep tick, counted by the nodes: on the critical path **{:.2} notifications and {:.2} wake-ups per tick**",
                l.critical_notified_per_tick, l.critical_wakeups_per_tick
            );
            if let Some(r) = self.tick_over_three_floor_hops {
                s += &format!("; tick p50 = **{r:.2}× three floor WaitSet hops** (64 B, same run)");
            }
            s += ".\n\n| node | notifications / tick | batch notifications / tick | wake-ups / tick |\n|---|---|---|---|\n";
            for n in &l.nodes {
                s += &format!(
                    "| {}{} | {:.3} | {:.3} | {:.3} |\n",
                    n.node,
                    if n.critical { " (critical path)" } else { "" },
                    n.notified_per_tick,
                    n.batch_notified_per_tick,
                    n.wakeups_per_tick
                );
            }
        }
        if let Some(p) = &self.python_law {
            s += &format!(
                "\nThe PID, {} s simulated, back to back: lockstep graph with the built-in position node {:.2} s ({:.1}×), with the position law in Python (examples/python/pid_position.py) {:.2} s (**{:.1}×**); the Python law costs **{:.1} µs a tick** more ({} ticks; same final state hash: {}).\n",
                p.sim_s,
                p.built_in_wall_s,
                p.sim_s / p.built_in_wall_s,
                p.python_wall_s,
                p.sim_s / p.python_wall_s,
                p.extra_per_tick_us,
                p.ticks,
                if p.same_hash { "yes" } else { "NO" }
            );
        }
        if let Some(m) = &self.monte_carlo {
            s += &format!(
                "\nMonte Carlo: {} seeds of the scenario ({} s, {}) on {} workers in {:.1} s: **{:.0} runs per minute**; 3D RMS min / mean / max {:.4} / {:.4} / {:.4} m.\n",
                m.runs,
                m.sim_s,
                m.controller,
                m.workers,
                m.wall_s,
                m.runs_per_minute,
                m.rms_3d_m[0],
                m.rms_3d_m[1],
                m.rms_3d_m[2]
            );
        }
        if !self.floods.is_empty() {
            s += &format!(
                "\n## Remote access under floods\n\nAn operator (mTLS + password) sends {} commands as fast as it can, {} times, 1.5 s apart, while a viewer reads the state.\n\n| transport | commands | answered | unanswered (worst flood) | rate-limited | gateway restarts | flood s (median / longest) | state Hz: configured / lowest second before / lowest second from a flood's start |\n|---|---|---|---|---|---|---|---|\n",
                super::remote::FLOOD_QUERIES,
                super::remote::FLOODS
            );
            for f in &self.floods {
                s += &format!(
                    "| {} | {} | {} | {} ({}) | {} | {} | {:.2} / {:.2} | {:.0} / {:.0} / {:.0} |\n",
                    f.transport,
                    f.commands,
                    f.answered,
                    f.unanswered,
                    f.worst_flood_unanswered,
                    f.rate_limited,
                    f.gateway_restarts,
                    f.flood_s[0],
                    f.flood_s[1],
                    f.telemetry_hz[0],
                    f.telemetry_hz[1],
                    f.telemetry_hz[2]
                );
            }
        }
        s += "\n## Aims (idle cases)\n\n| aim | measured | verdict |\n|---|---|---|\n";
        for a in &self.aims {
            s += &format!("| {} | {} | {} |\n", a.aim, a.measured, a.verdict);
        }
        s
    }

    /// One line on what `--rt` got.
    fn rt_summary(&self) -> String {
        if !self.options.rt {
            return "no --rt: SCHED_OTHER, unpinned, memory not locked".into();
        }
        let refused: Vec<&RtStatus> = self.rt.iter().filter(|r| !r.all_granted()).collect();
        match refused.first() {
            None => format!(
                "--rt: SCHED_FIFO {}, mlockall and pinning granted in all {} processes that asked",
                super::rt::FIFO_PRIORITY,
                self.rt.len()
            ),
            Some(r) => format!(
                "--rt asked, refused in {} of {} processes (e.g. {}: SCHED_FIFO {}, mlockall {}, pinning {})",
                refused.len(),
                self.rt.len(),
                r.process,
                r.sched_fifo,
                r.mlockall,
                r.pinning
            ),
        }
    }
}

fn first_word(s: &str) -> &str {
    s.split_whitespace().next().unwrap_or(s)
}

/// µs with the digits that matter.
fn us(v: Option<f64>) -> String {
    match v {
        None => "–".into(),
        Some(v) if v < 10.0 => format!("{v:.2}"),
        Some(v) if v < 100.0 => format!("{v:.1}"),
        Some(v) => format!("{v:.0}"),
    }
}

fn times(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{x:.1}×"))
}
