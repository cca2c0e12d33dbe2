//! The wire contracts of docs/zenoh.md and docs/hil.md, read off the Rust types by
//! serde-reflection (the field order and types postcard encodes), so that a document cannot drift
//! from the wire:
//!
//! - docs/zenoh.md's payload and command layouts are generated between its markers
//!   (`SKYLOOP_BLESS=1 cargo test --release -p skyloop-tests --test wire_layouts` rewrites them);
//! - docs/hil.md's tables of the link samples are checked, field by field, with their sizes;
//! - each contract's layouts are tied to its format version: a layout that changes without its
//!   version byte fails here, so an old peer refuses the new payload instead of misreading it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_reflection::{ContainerFormat, Format, Named, Registry, Tracer, TracerConfig};
use skyloop_bridge::command::{Arm, Envelope, Mode, Setpoint};
use skyloop_bridge::wire::WIRE_VERSION;
use skyloop_types::*;
use skyloop_vehicle_link::samples::{LINK_VERSION, LinkActuator, LinkSetpoint, LinkState};
use skyloop_zenoh_bridge::gateway::health::Health;

/// The digest of each gateway layout version's types as serde-reflection reads them (FNV-1a 64
/// of their description, so that the document's wording can change without a new version). A new layout gets a
/// new version: bump [`WIRE_VERSION`] and add the line this test prints.
const ZENOH_LAYOUTS: &[(u8, u64)] = &[(2, 0xb13b_f992_32fb_5b3c)];
/// The same for the vehicle link ([`LINK_VERSION`]).
const LINK_LAYOUTS: &[(u8, u64)] = &[(1, 0x8c1d_fb0a_4b3c_c10c)];

/// Stands for an envelope's body, which is one of the commands.
#[derive(Serialize, Deserialize)]
struct B;

fn trace<T: Serialize + for<'de> Deserialize<'de>>(tracer: &mut Tracer) {
    tracer
        .trace_simple_type::<T>()
        .unwrap_or_else(|e| panic!("tracing {}: {e}", std::any::type_name::<T>()));
}

fn registry(f: impl FnOnce(&mut Tracer)) -> Registry {
    let mut tracer = Tracer::new(TracerConfig::default());
    f(&mut tracer);
    tracer.registry().expect("every traced type is complete")
}

/// A type as docs/zenoh.md writes it: `u64`, `[f64; 3]`, `Vec<NodeHealth>`, `Option<String>`.
fn rust(f: &Format) -> String {
    match f {
        Format::TypeName(n) => n.clone(),
        Format::Bool => "bool".into(),
        Format::U32 => "u32".into(),
        Format::U64 => "u64".into(),
        Format::F32 => "f32".into(),
        Format::F64 => "f64".into(),
        Format::Str => "String".into(),
        Format::Seq(x) => format!("Vec<{}>", rust(x)),
        Format::Option(x) => format!("Option<{}>", rust(x)),
        Format::TupleArray { content, size } => format!("[{}; {size}]", rust(content)),
        other => panic!("no reading of {other:?} in the documents: add one"),
    }
}

fn fields(fs: &[Named<Format>]) -> String {
    let list: Vec<String> = fs
        .iter()
        .map(|n| format!("{}: {}", n.name, rust(&n.value)))
        .collect();
    format!("{{ {} }}", list.join(", "))
}

/// `line` broken after a comma where it would pass 104 columns, the rest indented by `indent`.
fn wrap(line: String, indent: usize) -> String {
    let mut out = String::new();
    let mut col = 0;
    for (i, part) in line.split_inclusive(", ").enumerate() {
        if i > 0 && col + part.trim_end().len() > 104 {
            out = out.trim_end().to_string() + "\n" + &" ".repeat(indent);
            col = indent;
        }
        out += part;
        col += part.len();
    }
    out
}

/// One line per container, in `order`; every container of the registry must be named there.
fn render(reg: &Registry, order: &[&str]) -> String {
    let unnamed: Vec<&String> = reg
        .keys()
        .filter(|k| !order.contains(&k.as_str()))
        .collect();
    assert!(
        unnamed.is_empty(),
        "types not placed in the document: {unnamed:?}"
    );
    let width = order.iter().map(|n| n.len()).max().unwrap_or(0);
    let mut out = String::new();
    for name in order {
        let c = reg
            .get(*name)
            .unwrap_or_else(|| panic!("{name} is not traced"));
        let line = match c {
            ContainerFormat::Struct(fs) => {
                wrap(format!("{name:<width$} {}", fields(fs)), width + 3)
            }
            ContainerFormat::UnitStruct => continue,
            ContainerFormat::Enum(variants) => {
                let alts: Vec<String> = variants
                    .iter()
                    .map(|(i, v)| match &v.value {
                        serde_reflection::VariantFormat::Unit => format!("{} ({i})", v.name),
                        serde_reflection::VariantFormat::Struct(fs) => {
                            format!("{} {} ({i})", v.name, fields(fs))
                        }
                        other => panic!("no reading of variant {other:?}"),
                    })
                    .collect();
                let pad = " ".repeat(width);
                format!("{name:<width$} = {}", alts.join(&format!("\n{pad} | ")))
            }
            other => panic!("no reading of {other:?}"),
        };
        out += &line;
        out.push('\n');
    }
    out
}

/// docs/zenoh.md's generated regions (the samples, then the commands) and the digest of the
/// layouts they show.
fn zenoh_layouts() -> ([(&'static str, String); 2], u64) {
    let samples = registry(|t| {
        trace::<Header>(t);
        trace::<VehicleState>(t);
        trace::<Reference>(t);
        trace::<AttitudeSetpoint>(t);
        trace::<ActuatorCommand>(t);
        trace::<Wind>(t);
        trace::<ControllerStatus>(t);
        trace::<Health>(t);
    });
    let commands = registry(|t| {
        trace::<Envelope<B>>(t);
        trace::<Setpoint>(t);
        trace::<Mode>(t);
        trace::<Arm>(t);
        trace::<B>(t);
    });
    let digest = fnv1a(&format!("{samples:?}{commands:?}"));
    let samples = render(
        &samples,
        &[
            "Header",
            "VehicleState",
            "Reference",
            "AttitudeSetpoint",
            "ActuatorCommand",
            "Wind",
            "ControllerStatus",
            "Health",
            "NodeHealth",
            "LinkHealth",
        ],
    );
    let commands = render(&commands, &["Envelope", "B", "Setpoint", "Mode", "Arm"]);
    let regions = [
        ("samples", format!("```text\n{samples}```\n")),
        ("commands", format!("```text\n{commands}```\n")),
    ];
    (regions, digest)
}

fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn doc(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../docs")
        .join(name)
}

/// The layouts in force must be the ones the version byte names.
fn tied(contract: &str, version: u8, digest: u64, known: &[(u8, u64)]) {
    let known: BTreeMap<u8, u64> = known.iter().copied().collect();
    assert_eq!(
        known.get(&version),
        Some(&digest),
        "{contract}: the layouts changed without their format version, or the version without \
         its layouts: bump the version byte and record ({version}, {digest:#018x})"
    );
}

#[test]
fn docs_zenoh_md_lists_the_gateway_layouts_of_its_version() {
    let path = doc("zenoh.md");
    let mut text = std::fs::read_to_string(&path).unwrap();
    let bless = std::env::var_os("SKYLOOP_BLESS").is_some();
    let (regions, digest) = zenoh_layouts();
    for (region, generated) in regions {
        let begin = format!("<!-- BEGIN generated by tests/wire_layouts.rs: {region} -->\n");
        let a = text
            .find(&begin)
            .unwrap_or_else(|| panic!("docs/zenoh.md has no marker {begin:?}"))
            + begin.len();
        let b = a + text[a..]
            .find("<!-- END generated -->")
            .unwrap_or_else(|| panic!("docs/zenoh.md's {region} region has no end marker"));
        if bless {
            text.replace_range(a..b, &generated);
        } else {
            assert_eq!(
                text[a..b],
                generated,
                "docs/zenoh.md's {region} layouts differ from the types: rerun with SKYLOOP_BLESS=1"
            );
        }
    }
    if bless {
        std::fs::write(&path, &text).unwrap();
    }
    let version = format!("one version byte (`{WIRE_VERSION:#04x}`)");
    assert!(text.contains(&version), "docs/zenoh.md must say {version}");
    let encoding = format!("skyloop-postcard/v{WIRE_VERSION};");
    assert!(
        text.contains(&encoding),
        "docs/zenoh.md must name {encoding}"
    );
    tied("gateway", WIRE_VERSION, digest, ZENOH_LAYOUTS);
}

/// A link field's type as docs/hil.md writes it (`u32`, `f32 × 3`) and its postcard size range.
fn link_field(f: &Format) -> (String, usize, usize) {
    match f {
        Format::U32 => ("u32".into(), 1, 5),
        Format::F32 => ("f32".into(), 4, 4),
        Format::TupleArray { content, size } => {
            let (t, lo, hi) = link_field(content);
            (format!("{t} × {size}"), lo * size, hi * size)
        }
        other => panic!("no link reading of {other:?}: add one to docs/hil.md and here"),
    }
}

#[test]
fn docs_hil_md_tables_are_the_link_samples_of_its_version() {
    let text = std::fs::read_to_string(doc("hil.md")).unwrap();
    let reg = registry(|t| {
        trace::<LinkState>(t);
        trace::<LinkSetpoint>(t);
        trace::<LinkActuator>(t);
    });
    for (name, c) in &reg {
        let ContainerFormat::Struct(fs) = c else {
            panic!("{name} is not a struct");
        };
        let rows: Vec<(String, String)> = (fs.iter())
            .map(|n| (n.name.clone(), link_field(&n.value).0))
            .collect();
        // One version byte, then the fields.
        let lo = 1 + fs.iter().map(|n| link_field(&n.value).1).sum::<usize>();
        let hi = 1 + fs.iter().map(|n| link_field(&n.value).2).sum::<usize>();
        let heading = text
            .lines()
            .position(|l| l.starts_with(&format!("### `{name}`")))
            .unwrap_or_else(|| panic!("docs/hil.md has no section on {name}"));
        let lines: Vec<&str> = text.lines().collect();
        assert!(
            lines[heading].ends_with(&format!(", {lo}–{hi} bytes")),
            "docs/hil.md: {name} is {lo}–{hi} bytes, the heading says {:?}",
            lines[heading]
        );
        let documented: Vec<(String, String)> = (lines[heading + 1..].iter())
            .skip_while(|l| !l.starts_with("| `"))
            .take_while(|l| l.starts_with("| `"))
            .map(|l| {
                let cells: Vec<&str> = l.split('|').map(str::trim).collect();
                (cells[1].trim_matches('`').to_string(), cells[2].to_string())
            })
            .collect();
        assert_eq!(
            documented, rows,
            "docs/hil.md's table of {name} differs from the type"
        );
    }
    let version = format!("the byte `{LINK_VERSION:#04x}` (the wire format version)");
    assert!(text.contains(&version), "docs/hil.md must say {version}");
    tied(
        "vehicle link",
        LINK_VERSION,
        fnv1a(&format!("{reg:?}")),
        LINK_LAYOUTS,
    );
}
