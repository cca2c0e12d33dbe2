//! A sweep spec (TOML, docs/sweeps.md): the base configuration, and studies, each a grid of
//! axes crossed with N random draws from stated ranges. `expand` turns it into the task list.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, anyhow, bail};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skyloop_control::laws;
use skyloop_types::{Config, W20_LIGHT_KT, W20_MODERATE_KT, W20_SEVERE_KT};

/// More tasks than this is a typo in a range, not a sweep (the manifest would run to gigabytes).
pub const MAX_TASKS: usize = 10_000_000;

/// The axes with a short name; any other axis is a dotted configuration key.
const NAMED_AXES: [(&str, &str); 5] = [
    ("seed", "seed"),
    ("turbulence", "wind.w20_kt"),
    ("mass_factor", "scenario.model_error.mass_factor"),
    ("inertia_factor", "scenario.model_error.inertia_factor"),
    ("trajectory", "mission.trajectory"),
];
const TURBULENCE: [(&str, f64); 3] = [
    ("light", W20_LIGHT_KT),
    ("moderate", W20_MODERATE_KT),
    ("severe", W20_SEVERE_KT),
];

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// Names the sweep: the Slurm job and the figures' titles.
    pub name: String,
    /// A configuration file under every task, relative to the spec; default the paper's scenario.
    #[serde(default)]
    pub config: Option<std::path::PathBuf>,
    /// Fields every task sets (dotted keys), after `config`.
    #[serde(default)]
    pub set: toml::Table,
    #[serde(default)]
    pub failure: Failure,
    #[serde(default)]
    pub slurm: Slurm,
    #[serde(default, rename = "study")]
    pub studies: Vec<StudySpec>,
}

/// One study: the product of its axes (each a list, `{ first, count }` integers or
/// `{ from, to, count }` evenly spaced), crossed with `draws` random points drawn uniformly
/// from `ranges` (`[low, high]`; integers for `seed`) with `draw_seed`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    pub name: String,
    /// Fields every task of the study sets (dotted keys), after the sweep's `set`: what makes
    /// the study a scenario of its own.
    #[serde(default)]
    pub set: toml::Table,
    #[serde(default)]
    pub axes: toml::Table,
    #[serde(default)]
    pub ranges: toml::Table,
    #[serde(default)]
    pub draws: usize,
    #[serde(default)]
    pub draw_seed: u64,
}

/// When a run that flew to its end counts as failed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Failure {
    /// A run whose largest 3D error exceeds this diverged, m. 5 m: ten times the worst error of
    /// any law on the paper's severe-turbulence case, and far outside the square it flies.
    pub diverged_max_error_m: f64,
}

impl Default for Failure {
    fn default() -> Self {
        Self {
            diverged_max_error_m: 5.0,
        }
    }
}

/// The generated `sweep.sbatch` (a Slurm array).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Slurm {
    /// At most this many array jobs run at once (the `%` of `--array`).
    pub throttle: usize,
    /// Tasks each array job runs one after the other; 0: the fewest that keep the array within
    /// `max_array_size`.
    pub tasks_per_job: usize,
    /// The cluster's MaxArraySize (Slurm's default 1001: array indices 0..=1000).
    pub max_array_size: usize,
    /// `--partition`, if set.
    pub partition: Option<String>,
    /// `--time` of one array job (e.g. "00:30:00"), if set.
    pub time: Option<String>,
    /// More `#SBATCH` options, each as written (e.g. "--account=lab").
    pub extra: Vec<String>,
}

impl Default for Slurm {
    fn default() -> Self {
        Self {
            throttle: 64,
            tasks_per_job: 0,
            max_array_size: 1001,
            partition: None,
            time: None,
            extra: Vec::new(),
        }
    }
}

impl Slurm {
    /// Tasks per array job for `tasks` tasks, or why the array cannot be formed.
    pub fn chunk(&self, tasks: usize) -> anyhow::Result<usize> {
        if self.throttle == 0 {
            bail!("slurm.throttle = 0 is out of range: it must be >= 1");
        }
        if self.max_array_size == 0 {
            bail!("slurm.max_array_size = 0 is out of range: it must be >= 1");
        }
        let least = tasks.div_ceil(self.max_array_size).max(1);
        match self.tasks_per_job {
            0 => Ok(least),
            k if k < least => bail!(
                "slurm.tasks_per_job = {k} gives {} array jobs, beyond slurm.max_array_size = {}: \
                 it must be >= {least} (or 0 to choose it), or raise max_array_size to the cluster's MaxArraySize",
                tasks.div_ceil(k),
                self.max_array_size
            ),
            k => Ok(k),
        }
    }
}

/// What one axis sets.
#[derive(Debug, Clone, PartialEq)]
enum Target {
    Controller,
    Key(String),
}

#[derive(Debug, Clone)]
struct Axis {
    name: String,
    target: Target,
    values: Vec<toml::Value>,
}

#[derive(Debug, Clone)]
struct Range {
    name: String,
    key: String,
    low: f64,
    high: f64,
}

/// A study, checked.
#[derive(Debug, Clone)]
struct Study {
    name: String,
    set: Vec<(String, toml::Value)>,
    axes: Vec<Axis>,
    ranges: Vec<Range>,
    draws: usize,
    draw_seed: u64,
}

/// The axes of a study, by kind: a grid axis takes few values, each run many times; a drawn
/// axis takes a new value at every draw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyAxes {
    pub name: String,
    pub grid: Vec<String>,
    pub drawn: Vec<String>,
}

/// One task of the plan: where it comes from and what it sets on the base configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedTask {
    pub study: String,
    pub controller: String,
    /// The value of each axis, as written in the spec (a drawn value as drawn).
    pub point: BTreeMap<String, serde_json::Value>,
    /// The configuration keys the point sets, in order.
    pub set: Vec<(String, toml::Value)>,
}

impl Spec {
    /// Reads and parses a spec file.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    pub fn parse(text: &str, origin: &str) -> anyhow::Result<Self> {
        toml::from_str(text).map_err(|e| anyhow!("{origin}: {e}"))
    }

    /// The base configuration: `config` (the spec's `config`, relative to `spec_dir`, unless
    /// given here) or the paper's scenario, then `set`.
    pub fn base(&self, spec_dir: &Path, config: Option<&Path>) -> anyhow::Result<Config> {
        let file = config
            .map(Path::to_path_buf)
            .or_else(|| self.config.as_ref().map(|p| spec_dir.join(p)));
        let cfg = match file {
            Some(p) => Config::load(&p)?,
            None => Config::default(),
        };
        let set = flatten(&self.set, "", &|_| false);
        Ok(cfg.with_values(&set, "set")?)
    }

    /// Every task, in order: study by study, the grid with `controller` outermost and the
    /// other axes in name order, each grid point crossed with the draws.
    pub fn expand(&self, base: &Config) -> anyhow::Result<(Vec<StudyAxes>, Vec<PlannedTask>)> {
        check_name("name", &self.name)?;
        if !(self.failure.diverged_max_error_m > 0.0
            && self.failure.diverged_max_error_m.is_finite())
        {
            bail!(
                "failure.diverged_max_error_m = {} is out of range: it must be finite and > 0",
                self.failure.diverged_max_error_m
            );
        }
        if self.studies.is_empty() {
            bail!(
                "the spec has no study: give it [[study]] tables, each with `axes` and/or `ranges` with `draws`"
            );
        }
        let mut studies = Vec::new();
        for s in &self.studies {
            if studies.iter().any(|t: &Study| t.name == s.name) {
                bail!("study `{}` is named twice: study names must differ", s.name);
            }
            studies.push(Study::check(s, base)?);
        }
        let total = studies
            .iter()
            .try_fold(0usize, |n, s| s.size().and_then(|k| n.checked_add(k)))
            .filter(|n| *n <= MAX_TASKS)
            .ok_or_else(|| {
                anyhow!(
                    "the spec makes more than {MAX_TASKS} tasks: check the axes' counts and `draws`"
                )
            })?;
        let mut tasks = Vec::with_capacity(total);
        for s in &studies {
            s.expand(&mut tasks);
        }
        let axes = studies
            .iter()
            .map(|s| StudyAxes {
                name: s.name.clone(),
                grid: s.axes.iter().map(|a| a.name.clone()).collect(),
                drawn: s.ranges.iter().map(|r| r.name.clone()).collect(),
            })
            .collect();
        Ok((axes, tasks))
    }
}

fn check_name(field: &str, name: &str) -> anyhow::Result<()> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if ok {
        Ok(())
    } else {
        bail!(
            "{field} = {name:?} is not a name: 1 to 64 letters, digits, `-` or `_` (it names files and the Slurm job)"
        )
    }
}

/// Dotted keys of the leaves of `t`; a table for which `leaf` says so is a leaf.
fn flatten(
    t: &toml::Table,
    prefix: &str,
    leaf: &dyn Fn(&toml::Table) -> bool,
) -> Vec<(String, toml::Value)> {
    let mut out = Vec::new();
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(inner) if !leaf(inner) => out.extend(flatten(inner, &key, leaf)),
            _ => out.push((key, v.clone())),
        }
    }
    out
}

/// `{ first, count }` or `{ from, to, count }`: a generated axis.
fn is_generated(t: &toml::Table) -> bool {
    t.contains_key("count")
}

/// The configuration key an axis sets, and what its value becomes there.
fn target(name: &str) -> Target {
    if name == "controller" {
        return Target::Controller;
    }
    let key = NAMED_AXES
        .iter()
        .find(|(n, _)| *n == name)
        .map_or(name, |(_, k)| *k);
    Target::Key(key.to_string())
}

/// An axis as a figure's label names it.
pub fn axis_label(name: &str) -> String {
    match name {
        "turbulence" => "turbulence W20 (kt)".into(),
        "mass_factor" => "model mass factor m̂/m after the fault".into(),
        "inertia_factor" => "model inertia factor Ĵ/J after the fault".into(),
        other => other.into(),
    }
}

fn as_f64(v: &toml::Value) -> Option<f64> {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

/// The values of a generated axis.
fn generate(field: &str, t: &toml::Table) -> anyhow::Result<Vec<toml::Value>> {
    let count = t
        .get("count")
        .and_then(toml::Value::as_integer)
        .filter(|c| *c >= 0)
        .ok_or_else(|| anyhow!("{field}.count must be an integer >= 0"))? as usize;
    if count > MAX_TASKS {
        bail!("{field}.count = {count} is out of range: it must be <= {MAX_TASKS}");
    }
    let keys: Vec<&str> = t.keys().map(String::as_str).collect();
    match keys.as_slice() {
        ["count", "first"] => {
            let first = t["first"]
                .as_integer()
                .ok_or_else(|| anyhow!("{field}.first must be an integer"))?;
            Ok((0..count as i64)
                .map(|i| toml::Value::Integer(first + i))
                .collect())
        }
        ["count", "from", "to"] => {
            let (from, to) = (as_f64(&t["from"]), as_f64(&t["to"]));
            let (Some(from), Some(to)) = (from, to) else {
                bail!("{field}.from and {field}.to must be numbers");
            };
            Ok((0..count)
                .map(|i| {
                    let f = if count == 1 {
                        0.0
                    } else {
                        i as f64 / (count - 1) as f64
                    };
                    toml::Value::Float(from + f * (to - from))
                })
                .collect())
        }
        _ => bail!(
            "{field}: a generated axis is {{ first = N, count = K }} (integers) or {{ from = A, to = B, count = K }} (evenly spaced), not keys {keys:?}"
        ),
    }
}

/// What a point's value is in the configuration: turbulence names are W20 figures.
fn config_value(axis: &str, v: &toml::Value) -> anyhow::Result<toml::Value> {
    if axis == "turbulence"
        && let Some(s) = v.as_str()
    {
        return TURBULENCE
            .iter()
            .find(|(n, _)| *n == s)
            .map(|(_, kt)| toml::Value::Float(*kt))
            .ok_or_else(|| {
                anyhow!("axis `turbulence`: `{s}` is not light, moderate, severe or a W20 in kt")
            });
    }
    Ok(v.clone())
}

fn json(v: &toml::Value) -> serde_json::Value {
    serde_json::to_value(v).expect("a TOML scalar is JSON")
}

impl StudySpec {
    /// The configuration the study's tasks share: `base` with the study's `set`.
    pub fn config(&self, base: &Config) -> anyhow::Result<Config> {
        let set = flatten(&self.set, "", &|_| false);
        Ok(base.with_values(&set, &format!("study `{}`, set", self.name))?)
    }
}

impl Study {
    fn check(s: &StudySpec, base: &Config) -> anyhow::Result<Self> {
        check_name("study name", &s.name)?;
        let at = |what: &str| format!("study `{}`, {what}", s.name);
        let set = flatten(&s.set, "", &|_| false);
        // The axes and ranges are checked on the study's own base.
        let base = &s.config(base)?;
        let mut axes = Vec::new();
        for (name, v) in flatten(&s.axes, "", &is_generated) {
            let field = at(&format!("axis `{name}`"));
            let values = match &v {
                toml::Value::Array(a) => a.clone(),
                toml::Value::Table(t) => generate(&field, t)?,
                other => {
                    bail!("{field}: expected a list of values or {{ first, count }}, not {other}")
                }
            };
            if values.is_empty() {
                bail!("{field} is empty: give it at least one value");
            }
            if let Some(bad) = values.iter().find(|v| v.is_array() || v.is_table()) {
                bail!("{field}: each value must be a number, string or boolean, not {bad}");
            }
            let axis = Axis {
                target: target(&name),
                name,
                values,
            };
            axis.check(base, &field)?;
            axes.push(axis);
        }
        // `controller` outermost, then the others in name order (flatten gives name order).
        axes.sort_by_key(|a| a.target != Target::Controller);
        if !axes.iter().any(|a| a.target == Target::Controller) {
            axes.insert(
                0,
                Axis {
                    name: "controller".into(),
                    target: Target::Controller,
                    values: laws::ALL
                        .map(|l| toml::Value::String(l.name.into()))
                        .to_vec(),
                },
            );
        }
        let mut ranges = Vec::new();
        for (name, v) in flatten(&s.ranges, "", &|_| false) {
            let field = at(&format!("range `{name}`"));
            if axes.iter().any(|a| a.name == name) {
                bail!("{field}: `{name}` is an axis of the study already");
            }
            let bounds = v.as_array().and_then(|a| match a.as_slice() {
                [low, high] => Some([as_f64(low)?, as_f64(high)?]),
                _ => None,
            });
            let Some([low, high]) = bounds else {
                bail!("{field}: expected [low, high], two numbers, not {v}");
            };
            if !(low.is_finite() && high.is_finite() && low <= high) {
                bail!(
                    "{field} = [{low}, {high}] is out of range: it must be finite with low <= high"
                );
            }
            let Target::Key(key) = target(&name) else {
                bail!("{field}: the controller is chosen from a list (axes.controller), not drawn");
            };
            let range = Range {
                name,
                key,
                low,
                high,
            };
            for x in [low, high] {
                base.with_values(&[(range.key.clone(), range.value(x))], &field)?;
            }
            ranges.push(range);
        }
        match (ranges.is_empty(), s.draws) {
            (false, 0) => bail!(
                "{}: `ranges` needs `draws` = N, the number of random points",
                at("draws")
            ),
            (true, n) if n > 0 => bail!(
                "{}: draws = {n} with no `ranges` would repeat one point {n} times",
                at("draws")
            ),
            _ => {}
        }
        Ok(Study {
            name: s.name.clone(),
            set,
            axes,
            ranges,
            draws: s.draws,
            draw_seed: s.draw_seed,
        })
    }

    fn size(&self) -> Option<usize> {
        self.axes
            .iter()
            .try_fold(self.draws.max(1), |n, a| n.checked_mul(a.values.len()))
    }

    fn expand(&self, out: &mut Vec<PlannedTask>) {
        let draws: Vec<Vec<(usize, toml::Value)>> = (0..self.draws as u64)
            .map(|i| {
                // A stream per draw: draw i is the same whatever the count.
                let mut rng = ChaCha8Rng::seed_from_u64(self.draw_seed);
                rng.set_stream(i);
                self.ranges
                    .iter()
                    .enumerate()
                    .map(|(r, range)| (r, range.draw(&mut rng)))
                    .collect()
            })
            .collect();
        let draws = if draws.is_empty() {
            vec![Vec::new()]
        } else {
            draws
        };
        let sizes: Vec<usize> = self.axes.iter().map(|a| a.values.len()).collect();
        let grid: usize = sizes.iter().product();
        for g in 0..grid {
            // Mixed radix, the last axis fastest.
            let mut rest = g;
            let mut picks = vec![0; sizes.len()];
            for (pick, size) in picks.iter_mut().zip(&sizes).rev() {
                *pick = rest % size;
                rest /= size;
            }
            for draw in &draws {
                let mut task = PlannedTask {
                    study: self.name.clone(),
                    controller: String::new(),
                    point: BTreeMap::new(),
                    set: self.set.clone(),
                };
                for (axis, &pick) in self.axes.iter().zip(&picks) {
                    let v = &axis.values[pick];
                    task.point.insert(axis.name.clone(), json(v));
                    match &axis.target {
                        Target::Controller => {
                            task.controller = v.as_str().expect("checked").to_string()
                        }
                        Target::Key(key) => task
                            .set
                            .push((key.clone(), config_value(&axis.name, v).expect("checked"))),
                    }
                }
                for (r, v) in draw {
                    let range = &self.ranges[*r];
                    task.point.insert(range.name.clone(), json(v));
                    task.set.push((range.key.clone(), v.clone()));
                }
                out.push(task);
            }
        }
    }
}

impl Axis {
    /// Every value is a controller, or sets its key to something the configuration takes.
    fn check(&self, base: &Config, field: &str) -> anyhow::Result<()> {
        for v in &self.values {
            match &self.target {
                Target::Controller => {
                    let name = v
                        .as_str()
                        .ok_or_else(|| anyhow!("{field}: a controller is a name, not {v}"))?;
                    laws::named(name).with_context(|| field.to_string())?;
                }
                Target::Key(key) => {
                    let value = config_value(&self.name, v)?;
                    base.with_values(&[(key.clone(), value)], field)?;
                }
            }
        }
        Ok(())
    }
}

impl Range {
    fn value(&self, x: f64) -> toml::Value {
        if self.key == "seed" {
            toml::Value::Integer(x as i64)
        } else {
            toml::Value::Float(x)
        }
    }

    fn draw(&self, rng: &mut ChaCha8Rng) -> toml::Value {
        if self.key == "seed" {
            toml::Value::Integer(rng.random_range(self.low as i64..=self.high as i64))
        } else {
            toml::Value::Float(self.low + (self.high - self.low) * rng.random::<f64>())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tasks(text: &str) -> Vec<PlannedTask> {
        Spec::parse(&format!("name = \"s\"\n[[study]]\n{text}"), "test")
            .unwrap()
            .expand(&Config::default())
            .unwrap()
            .1
    }

    #[test]
    fn a_grid_is_the_product_controller_outermost_last_axis_fastest() {
        let t = tasks(
            "name = \"g\"\naxes.seed = { first = 3, count = 2 }\naxes.controller = [\"pid\", \"rabc\"]\naxes.mass_factor = { from = 0.8, to = 1.2, count = 3 }\n",
        );
        assert_eq!(t.len(), 12);
        let key = |t: &PlannedTask| {
            (
                t.controller.clone(),
                t.point["mass_factor"].as_f64().unwrap(),
                t.point["seed"].as_i64().unwrap(),
            )
        };
        assert_eq!(key(&t[0]), ("pid".into(), 0.8, 3));
        assert_eq!(key(&t[1]), ("pid".into(), 0.8, 4));
        assert_eq!(key(&t[2]), ("pid".into(), 1.0, 3));
        assert_eq!(key(&t[11]), ("rabc".into(), 1.2, 4));
        assert_eq!(
            t[2].set,
            [
                (
                    "scenario.model_error.mass_factor".to_string(),
                    toml::Value::Float(1.0)
                ),
                ("seed".to_string(), toml::Value::Integer(3)),
            ]
        );
    }

    #[test]
    fn with_no_controller_axis_every_law_flies_and_named_values_resolve() {
        let t = tasks("name = \"t\"\naxes.turbulence = [\"severe\", 20]\n");
        assert_eq!(t.len(), 2 * laws::ALL.len());
        assert_eq!(t[0].point["turbulence"], "severe");
        assert_eq!(
            t[0].set[0],
            ("wind.w20_kt".into(), toml::Value::Float(W20_SEVERE_KT))
        );
        assert_eq!(t[1].set[0].1, toml::Value::Integer(20));
    }

    #[test]
    fn draw_i_is_the_same_whatever_the_count_and_stays_in_its_range() {
        let spec = |n: usize| {
            format!(
                "name = \"d\"\naxes.controller = [\"pid\"]\ndraws = {n}\ndraw_seed = 9\nranges.mass_factor = [0.7, 1.3]\nranges.seed = [1, 1000]\n"
            )
        };
        let (few, many) = (tasks(&spec(3)), tasks(&spec(50)));
        assert_eq!(few[..], many[..3]);
        for t in &many {
            let m = t.point["mass_factor"].as_f64().unwrap();
            let s = t.point["seed"].as_i64().unwrap();
            assert!((0.7..=1.3).contains(&m) && (1..=1000).contains(&s), "{t:?}");
        }
        let seeds: std::collections::BTreeSet<i64> = many
            .iter()
            .map(|t| t.point["seed"].as_i64().unwrap())
            .collect();
        assert!(seeds.len() > 45, "draws differ: {seeds:?}");
        let other = tasks(&spec(3).replace("draw_seed = 9", "draw_seed = 10"));
        assert_ne!(few, other);
    }

    #[test]
    fn the_array_is_chunked_to_fit_max_array_size() {
        let s = Slurm::default();
        assert_eq!(s.chunk(66).unwrap(), 1);
        assert_eq!(s.chunk(1001).unwrap(), 1);
        assert_eq!(s.chunk(1002).unwrap(), 2);
        assert_eq!(s.chunk(100_000).unwrap(), 100);
        let fixed = Slurm {
            tasks_per_job: 150,
            ..Slurm::default()
        };
        assert_eq!(fixed.chunk(100_000).unwrap(), 150);
        let small = Slurm {
            tasks_per_job: 10,
            ..Slurm::default()
        };
        assert!(
            small
                .chunk(100_000)
                .unwrap_err()
                .to_string()
                .contains(">= 100")
        );
    }
}

#[cfg(test)]
mod shipped_specs {
    use super::*;

    #[test]
    fn the_specs_in_eval_sweeps_plan() {
        let laws = laws::ALL.len();
        for (text, n) in [
            // The boundary layer for I&I-BSMC alone, 7 mass factors and 3 intensities for all.
            (super::super::DEFAULT_SPEC, 6 + 10 * laws),
            (include_str!("../../sweeps/monte-carlo.toml"), 3000),
            // The suite's (`skyloop suite`): 9 scenarios of 3 seeds.
            (include_str!("../../sweeps/suite.toml"), 9 * 3 * laws),
        ] {
            let spec = Spec::parse(text, "shipped").unwrap();
            let (_, tasks) = spec.expand(&Config::default()).unwrap();
            assert_eq!(tasks.len(), n, "{}", spec.name);
        }
    }
}
