//! `skyloop bench`: the latency and performance suite. What each hop and the whole control
//! loop cost on this machine, against the alternatives, in one command:
//!
//! 1. the floor: a raw iceoryx2 hop between two processes, busy-polling and woken through a
//!    WaitSet, 64 B … 64 KiB ([`floor`]);
//! 2. the control loop in real time at 1 kHz, hop by hop and end to end ([`graph`]);
//! 3. the same chain over iceoryx2, Zenoh TCP and UDP on loopback, with the ratios ([`chain`]);
//! 4. the hops that leave the host: the Zenoh gateway ([`gateway`]) and the HIL link ([`hil`]);
//! 5. throughput: the lockstep graph against the in-process run ([`graph`]), and a Monte
//!    Carlo sweep on all cores ([`monte_carlo`]);
//! 6. every latency case again under a CPU hog on the last CPU ([`rt::Hog`]).
//!
//! Latencies come from CLOCK_MONOTONIC stamps in the samples' headers and accumulate in HDR
//! histograms ([`stats`]); [`report`] writes the table, `latency.md`, `latency.json` and the
//! figures. The measuring processes are the `skyloop` binary's hidden `bench-peer` ([`peer`]).

// What nix leaves unsafe, or lacks, is wrapped once, in `sys`; nowhere else.
#![deny(unsafe_code)]

pub mod chain;
pub mod floor;
pub mod gateway;
pub mod graph;
pub mod hil;
pub mod mavlink;
pub mod monte_carlo;
pub mod net;
pub mod peer;
pub mod pki;
pub mod remote;
pub mod report;
pub mod rt;
#[allow(unsafe_code)]
mod sys;

use std::cell::RefCell;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use self::chain::{StageSpec, Transport};
use self::floor::{FLOOR_SIZES, FloorSpec, Wake};
use self::peer::{PeerReport, PeerSpec, Series};
use self::pki::Scheme;
use self::rt::RtStatus;
use skyloop_runtime::launch::Launch;
use skyloop_runtime::stats::Latency;

/// The parts of the suite, for `--only`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
pub enum Section {
    /// Case 1: the raw iceoryx2 hop.
    Floor,
    /// Case 2: the control loop in real time.
    Loop,
    /// Case 3: the chain over iceoryx2, Zenoh TCP and UDP, and the other hops (Zenoh gateway, HIL
    /// link, MAVLink serial line and ground-station endpoint).
    Transports,
    /// Case 5: lockstep graph against in-process, and the Monte Carlo sweep.
    Throughput,
    /// Case 6: remote access under floods of commands, over QUIC and TLS.
    Remote,
}

/// What `skyloop bench` runs. [`BenchOptions::full`] holds the defaults; [`BenchOptions::quick`]
/// scales them down to finish in about two minutes on two cores.
#[derive(Debug, Clone, Serialize)]
pub struct BenchOptions {
    /// Floor sample sizes, header included, each one of [`FLOOR_SIZES`]. Default: all six
    /// (64 B … 64 KiB); quick: 64 B, 4 KiB, 64 KiB.
    pub floor_sizes: Vec<usize>,
    /// Samples measured per floor case. Default 10 000; quick 500.
    pub floor_samples: u64,
    /// Rate of the floor source, Hz. Default 2 000.
    pub floor_rate_hz: f64,
    /// Samples (ticks) sent before a floor case (chain) starts counting. Default 200; quick 100.
    pub warmup: u64,
    /// Seconds of the real-time graph (case 2). Default 30; quick 3.
    pub realtime_s: f64,
    /// Ticks measured per transport chain, at the scenario's rate (1 kHz). Default 10 000; quick 1 000.
    pub chain_ticks: u64,
    /// Simulated seconds of the lockstep graph and the in-process run. Default: the scenario's
    /// (110 s, the paper's mission); quick: 10 s.
    pub lockstep_s: f64,
    /// Seeds of the Monte Carlo sweep. Default 32; quick 4.
    pub monte_carlo_runs: usize,
    /// Repeat every latency case with a CPU hog on the last CPU. Default true.
    pub under_load: bool,
    /// SCHED_FIFO, mlockall and CPU pinning for the measuring processes. Default false.
    pub rt: bool,
    /// Run the zero-drop soak instead of the suite: the real-time graph for this many seconds.
    /// Default: no soak; `--soak` alone is 600 s.
    pub soak_s: Option<f64>,
    /// The parts that run. Default: all of them.
    pub sections: Vec<Section>,
    /// The transports the command floods go over (the remote part). Default: QUIC and TLS;
    /// quick: QUIC alone, the default transport, since zenoh 1.10.2's TLS link can abort the
    /// station inside rustls under a flood (eclipse-zenoh/zenoh#2557, docs/zenoh.md), which
    /// the full suite is there to show.
    pub flood_transports: Vec<Scheme>,
    /// A Python interpreter with the skyloop package (`pip install ./python`), for the lockstep
    /// graph with the position law in Python; without one that row is left out, saying so.
    /// Default: `SKYLOOP_PYTHON`, else `python3`, if it imports skyloop.
    pub python: Option<String>,
}

impl BenchOptions {
    /// The defaults: the full suite, about five minutes on two cores.
    pub fn full(scenario_s: f64) -> Self {
        Self {
            floor_sizes: FLOOR_SIZES.to_vec(),
            floor_samples: 10_000,
            floor_rate_hz: 2_000.0,
            warmup: 200,
            realtime_s: 30.0,
            chain_ticks: 10_000,
            lockstep_s: scenario_s,
            monte_carlo_runs: 32,
            under_load: true,
            rt: false,
            soak_s: None,
            sections: vec![
                Section::Floor,
                Section::Loop,
                Section::Transports,
                Section::Throughput,
                Section::Remote,
            ],
            flood_transports: Scheme::SECURE.to_vec(),
            python: graph::python_with_skyloop(),
        }
    }

    /// About two minutes on two cores.
    pub fn quick(scenario_s: f64) -> Self {
        Self {
            floor_sizes: vec![64, 4096, 65536],
            floor_samples: 500,
            warmup: 100,
            realtime_s: 3.0,
            chain_ticks: 1_000,
            lockstep_s: scenario_s.min(10.0),
            monte_carlo_runs: 4,
            flood_transports: vec![Scheme::Quic],
            ..Self::full(scenario_s)
        }
    }

    /// Refuses values out of range, naming the option and its limit.
    pub fn validate(&self) -> anyhow::Result<()> {
        let out_of_range = |field: &str, value: &dyn std::fmt::Display, limit: &str| {
            anyhow::anyhow!("`{field}` = {value} is out of range: it must be {limit}")
        };
        if let Some(s) = self.floor_sizes.iter().find(|s| !FLOOR_SIZES.contains(s)) {
            return Err(out_of_range(
                "floor_sizes",
                s,
                &format!("one of {FLOOR_SIZES:?}"),
            ));
        }
        let positive = |field: &str, v: f64, max: f64| {
            if v.is_finite() && v > 0.0 && v <= max {
                Ok(())
            } else {
                Err(out_of_range(field, &v, &format!("finite, > 0 and ≤ {max}")))
            }
        };
        positive("floor_rate_hz", self.floor_rate_hz, 100_000.0)?;
        positive("realtime_s (--seconds)", self.realtime_s, 86_400.0)?;
        positive("lockstep_s (--duration)", self.lockstep_s, 86_400.0)?;
        if let Some(s) = self.soak_s {
            positive("soak_s (--soak)", s, 86_400.0)?;
        }
        for (field, v) in [
            ("floor_samples (--samples)", self.floor_samples),
            ("chain_ticks (--ticks)", self.chain_ticks),
            ("monte_carlo_runs (--runs)", self.monte_carlo_runs as u64),
        ] {
            if !(1..=10_000_000).contains(&v) {
                return Err(out_of_range(field, &v, "in 1..=10000000"));
            }
        }
        if self.warmup > 100_000 {
            return Err(out_of_range("warmup", &self.warmup, "≤ 100000"));
        }
        if let Some(p) = &self.python
            && !graph::imports_skyloop(p)
        {
            anyhow::bail!(
                "`python` (--python) = {p:?} cannot import skyloop: pip install ./python into it"
            );
        }
        Ok(())
    }

    fn runs(&self, s: Section) -> bool {
        self.sections.contains(&s)
    }
}

/// Which table a case belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Group {
    FloorBusyPoll,
    FloorWaitSet,
    ControlLoop,
    Chain(Transport),
    Lockstep,
    Soak,
    Gateway,
    HilSerial,
    MavlinkSerial,
    MavlinkEndpoint,
}

impl Group {
    pub fn title(self) -> String {
        match self {
            Self::FloorBusyPoll => "floor: iceoryx2 hop, busy-poll".into(),
            Self::FloorWaitSet => "floor: iceoryx2 hop, WaitSet wake-up".into(),
            Self::ControlLoop => "control loop: real-time graph at 1 kHz".into(),
            Self::Chain(t) => format!("chain over {}", t.name()),
            Self::Lockstep => "lockstep graph (throughput run)".into(),
            Self::Soak => "soak: real-time graph at 1 kHz".into(),
            Self::Gateway => "other hops: Zenoh gateway at 1 kHz".into(),
            Self::HilSerial => {
                "other hops: HIL link over the emulated 921600-baud line, 250 Hz".into()
            }
            Self::MavlinkSerial => {
                "other hops: MAVLink over the emulated 921600-baud line, 250 Hz".into()
            }
            Self::MavlinkEndpoint => "other hops: MAVLink endpoint telemetry to a station".into(),
        }
    }

    /// File name stem of the group's figure.
    pub fn stem(self) -> &'static str {
        match self {
            Self::FloorBusyPoll => "floor-busy-poll",
            Self::FloorWaitSet => "floor-waitset",
            Self::ControlLoop => "control-loop",
            Self::Chain(Transport::Iceoryx2) => "chain-iceoryx2",
            Self::Chain(Transport::ZenohTcp) => "chain-zenoh-tcp",
            Self::Chain(Transport::Udp) => "chain-udp",
            Self::Lockstep => "lockstep-graph",
            Self::Soak => "soak",
            Self::Gateway => "gateway-hop",
            Self::HilSerial => "hil-serial-hop",
            Self::MavlinkSerial => "mavlink-serial-hop",
            Self::MavlinkEndpoint => "mavlink-endpoint-hop",
        }
    }
}

/// One measured latency: a row of the table.
#[derive(Debug, Clone)]
pub struct Case {
    pub group: Group,
    pub name: String,
    pub under_load: bool,
    pub latency: Latency,
}

/// What a bench peer measures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum Role {
    FloorSource(FloorSpec),
    FloorSink(FloorSpec),
    Stage(StageSpec),
}

/// A bench peer: `skyloop bench-peer SPEC`, which the suite starts ([`peer`]).
pub fn peer(spec_json: &str) -> anyhow::Result<()> {
    peer::serve(spec_json, |role: &Role| -> anyhow::Result<Series> {
        match role {
            Role::FloorSource(f) => floor::source(f),
            Role::FloorSink(f) => floor::sink(f),
            Role::Stage(s) => chain::stage(s),
        }
    })
}

/// The vehicle name of everything the bench runs: `skyloop/bench/<topic>`.
pub const VEHICLE: &str = "bench";

/// What every case needs: the options, the launch of the graph cases, where to write, and the `--rt` outcomes collected along the way.
pub struct Plan {
    pub opts: BenchOptions,
    pub launch: Launch,
    pub out: PathBuf,
    /// The control rate: 1 / the scenario's dt (1 kHz).
    pub rate_hz: f64,
    cpus: usize,
    rt: RefCell<Vec<RtStatus>>,
}

impl Plan {
    /// The graph cases fly `launch` as vehicle [`VEHICLE`], so that a graph already flying the
    /// launch's own vehicle on this host neither refuses the bench nor meets its samples.
    pub fn new(opts: BenchOptions, mut launch: Launch, out: PathBuf) -> Self {
        launch.vehicle = VEHICLE.into();
        let rate_hz = 1.0 / launch.config.scenario.dt_s;
        Self {
            opts,
            launch,
            out,
            rate_hz,
            cpus: rt::cpus(),
            rt: RefCell::new(Vec::new()),
        }
    }

    /// The spec of the `slot`-th process of a case: pinned to CPU `slot mod cpus` with `--rt`.
    fn peer(&self, name: String, slot: usize, role: Role) -> PeerSpec<Role> {
        PeerSpec {
            name,
            rt: self.opts.rt,
            cpu: self.opts.rt.then_some(slot % self.cpus),
            role,
        }
    }

    fn note_rt(&self, reports: &[PeerReport]) {
        for status in reports.iter().filter_map(|r| r.rt.clone()) {
            self.note(status);
        }
    }

    fn note(&self, status: RtStatus) {
        self.rt.borrow_mut().push(status);
    }

    /// The CPU of the hog: the last one.
    pub fn hog_cpu(&self) -> usize {
        self.cpus - 1
    }
}

/// One unit of work of the progress bar.
#[derive(Debug, Clone, Copy)]
enum Step {
    Floor(Wake, usize),
    Realtime,
    Chain(Transport),
    Lockstep,
    PythonLaw,
    MonteCarlo,
    Soak(f64),
    Gateway(Scheme),
    Floods(Scheme),
    HilSerial,
    MavlinkSerial,
    MavlinkEndpoint,
}

impl Step {
    fn label(self) -> String {
        match self {
            Self::Floor(w, s) => format!("floor {w:?} {}", floor::size_label(s)),
            Self::Realtime => "real-time graph".into(),
            Self::Chain(t) => format!("chain over {}", t.name()),
            Self::Lockstep => "lockstep graph vs in-process".into(),
            Self::PythonLaw => "lockstep graph with the position law in Python".into(),
            Self::MonteCarlo => "Monte Carlo".into(),
            Self::Soak(s) => format!("soak {s} s"),
            Self::Gateway(s) => format!("Zenoh gateway hop over {}", s.name()),
            Self::Floods(s) => format!("{} floods over {}", remote::FLOODS, s.name()),
            Self::HilSerial => "HIL serial hop".into(),
            Self::MavlinkSerial => "MAVLink serial hop".into(),
            Self::MavlinkEndpoint => "MAVLink endpoint hop".into(),
        }
    }

    fn is_latency(self) -> bool {
        matches!(
            self,
            Self::Floor(..)
                | Self::Realtime
                | Self::Chain(_)
                | Self::Gateway(_)
                | Self::HilSerial
                | Self::MavlinkSerial
                | Self::MavlinkEndpoint
        )
    }
}

fn steps(o: &BenchOptions) -> Vec<(Step, bool)> {
    let mut steps = Vec::new();
    if let Some(s) = o.soak_s {
        return vec![(Step::Soak(s), false)];
    }
    if o.runs(Section::Floor) {
        for wake in [Wake::BusyPoll, Wake::WaitSet] {
            steps.extend(o.floor_sizes.iter().map(|&s| Step::Floor(wake, s)));
        }
    }
    if o.runs(Section::Loop) {
        steps.push(Step::Realtime);
    }
    if o.runs(Section::Transports) {
        steps.extend(Transport::ALL.map(Step::Chain));
        steps.push(Step::Gateway(Scheme::Tcp));
        steps.extend(Scheme::SECURE.map(Step::Gateway));
        steps.extend([Step::HilSerial, Step::MavlinkSerial, Step::MavlinkEndpoint]);
    }
    // Idle and under load side by side, so that both meet the same background.
    let mut out: Vec<(Step, bool)> = steps
        .into_iter()
        .flat_map(|s| {
            std::iter::once((s, false)).chain((o.under_load && s.is_latency()).then_some((s, true)))
        })
        .collect();
    if o.runs(Section::Throughput) {
        out.extend([
            (Step::Lockstep, false),
            (Step::PythonLaw, false),
            (Step::MonteCarlo, false),
        ]);
    }
    if o.runs(Section::Remote) {
        out.extend(o.flood_transports.iter().map(|&s| (Step::Floods(s), false)));
    }
    out
}

/// Runs the suite and gathers the report (figures are written by [`report::write`]).
pub fn run(plan: &Plan, quiet: bool) -> anyhow::Result<report::Report> {
    let before = report::Conditions::now(plan);
    let steps = steps(&plan.opts);
    let bar = skyloop_eval::output::progress_bar("bench", quiet);
    bar.set_length(steps.len() as u64);
    let mut results = report::Results::default();
    for (step, under_load) in steps {
        bar.set_message(format!(
            "{}{}",
            step.label(),
            if under_load { " + CPU hog" } else { "" }
        ));
        let _hog = under_load
            .then(|| rt::Hog::start(plan.hog_cpu()))
            .transpose()?;
        match step {
            Step::Floor(wake, size) => results
                .cases
                .push(floor::case(plan, wake, size, under_load)?),
            Step::Realtime => results.cases.extend(graph::realtime(
                plan,
                plan.opts.realtime_s,
                Group::ControlLoop,
                under_load,
            )?),
            Step::Chain(t) => results.cases.extend(chain::cases(plan, t, under_load)?),
            Step::Lockstep => {
                let (throughput, cases) = graph::lockstep(plan, plan.opts.lockstep_s)?;
                results.lockstep = Some(throughput);
                results.cases.extend(cases);
            }
            Step::PythonLaw => {
                results.python_law = match &plan.opts.python {
                    Some(python) => Some(graph::python_law(plan, plan.opts.lockstep_s, python)?),
                    None => {
                        tracing::warn!(
                            "no Python with the skyloop package (pip install ./python; SKYLOOP_PYTHON): the Python law's row is left out"
                        );
                        None
                    }
                }
            }
            Step::MonteCarlo => {
                results.monte_carlo = Some(monte_carlo::run(
                    &plan.launch.config,
                    skyloop_control::laws::named(&plan.launch.controller)?,
                    plan.opts.monte_carlo_runs,
                )?)
            }
            Step::Soak(s) => results
                .cases
                .extend(graph::realtime(plan, s, Group::Soak, false)?),
            Step::Gateway(s) => results.cases.push(gateway::case(plan, under_load, s)?),
            Step::Floods(s) => results.floods.push(remote::floods(plan, s)?),
            Step::HilSerial => results.cases.push(hil::case(plan, under_load)?),
            Step::MavlinkSerial => results.cases.push(mavlink::case(plan, under_load)?),
            Step::MavlinkEndpoint => results
                .cases
                .push(mavlink::endpoint_case(plan, under_load)?),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(report::Report::new(plan, before, results))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_errors_name_the_option() {
        BenchOptions::full(110.0).validate().unwrap();
        BenchOptions::quick(110.0).validate().unwrap();
        let bad = BenchOptions {
            floor_sizes: vec![100],
            ..BenchOptions::quick(110.0)
        };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("floor_sizes") && e.contains("65536"), "{e}");
        let e = BenchOptions {
            monte_carlo_runs: 0,
            ..BenchOptions::quick(110.0)
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(e.contains("--runs") && e.contains("1..="), "{e}");
        let e = BenchOptions {
            soak_s: Some(-1.0),
            ..BenchOptions::quick(110.0)
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(e.contains("--soak") && e.contains("> 0"), "{e}");
    }

    #[test]
    fn latency_cases_come_idle_then_loaded_and_soak_runs_alone() {
        let o = BenchOptions {
            sections: vec![Section::Loop, Section::Throughput],
            ..BenchOptions::quick(110.0)
        };
        let s: Vec<String> = steps(&o)
            .iter()
            .map(|(s, l)| format!("{}{}", s.label(), if *l { "+" } else { "" }))
            .collect();
        assert_eq!(
            s,
            [
                "real-time graph",
                "real-time graph+",
                "lockstep graph vs in-process",
                "lockstep graph with the position law in Python",
                "Monte Carlo"
            ]
        );
        let soak = BenchOptions {
            soak_s: Some(600.0),
            ..BenchOptions::quick(110.0)
        };
        assert_eq!(steps(&soak).len(), 1);
    }
}
