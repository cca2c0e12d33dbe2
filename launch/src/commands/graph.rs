//! `skyloop graph`: a launch file's graph checked and printed, nothing started.

use super::run::{RunArgs, resolve_launch};

pub fn run(a: RunArgs) -> anyhow::Result<()> {
    #[derive(serde::Serialize)]
    struct Graph {
        nodes: Vec<skyloop_runtime::launch::NodeSpec>,
    }
    let graph = Graph {
        nodes: resolve_launch(&a)?.nodes,
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&graph)?);
    } else {
        print!("{}", toml::to_string(&graph)?);
    }
    Ok(())
}
