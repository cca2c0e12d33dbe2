//! The command line itself: every subcommand is listed and explains itself. (The workspace's
//! integration tests, in tests/, run this package's binary; being its own test also has
//! `cargo test` build it.)

use std::process::Command;

const SUBCOMMANDS: [&str; 12] = [
    "sim", "table2", "sweep", "suite", "run", "graph", "bench", "report", "monitor", "cmd", "node",
    "config",
];

fn help(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_skyloop"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "skyloop {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn every_subcommand_is_listed_and_explains_itself() {
    let top = help(&["--help"]);
    for sub in SUBCOMMANDS {
        assert!(
            top.lines()
                .any(|l| l.trim_start().starts_with(&format!("{sub} "))),
            "`{sub}` missing from skyloop --help:\n{top}"
        );
        let own = help(&[sub, "--help"]);
        assert!(
            own.contains("Usage: skyloop"),
            "skyloop {sub} --help:\n{own}"
        );
    }
}

#[test]
fn the_controller_option_lists_every_law_with_its_line() {
    let sim = help(&["sim", "--help"]);
    for law in [
        "iibsmc",
        "pid",
        "qism",
        "rabc",
        "geometric",
        "iibsmc-pid",
        "indi",
        "iibsmc-fixed",
    ] {
        assert!(
            sim.contains(&format!("{law}:")),
            "{law} missing from skyloop sim --help:\n{sim}"
        );
    }
}
