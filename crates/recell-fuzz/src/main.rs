//! `recell-fuzz`: runs the structure-aware fuzzer on one, several or all
//! parsers, single-threaded, and prints per parser the cases, the accepted
//! cases, the crashes and the slowest case (`--json`: one JSON document).
//! Exit code 1 when a case crashed; crashing inputs are written to `--crashes DIR`.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use recell_fuzz::{Budget, all, fuzz};
use serde_json::json;

/// Fuzz recell's file parsers in-process.
#[derive(Debug, Parser)]
#[command(name = "recell-fuzz")]
struct Args {
    /// Parser to fuzz (repeatable; default: every one). `--list` shows them.
    #[arg(long)]
    target: Vec<String>,
    /// List the parsers and exit.
    #[arg(long)]
    list: bool,
    /// Cases per parser.
    #[arg(long, default_value_t = 10_000)]
    cases: u64,
    /// Stop each parser after this many seconds (whichever comes first).
    #[arg(long)]
    seconds: Option<f64>,
    /// A case slower than this counts as over the limit, ms.
    #[arg(long, default_value_t = 2000)]
    limit_ms: u64,
    /// Seed of the case stream.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder for the inputs that crashed and the slowest input of each parser.
    #[arg(long)]
    crashes: Option<PathBuf>,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    json: bool,
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(true) => std::process::ExitCode::SUCCESS,
        Ok(false) => std::process::ExitCode::from(1),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

fn run() -> anyhow::Result<bool> {
    let args = Args::try_parse().map_err(|e| {
        let _ = e.print();
        anyhow::anyhow!("bad arguments")
    })?;
    let targets = all();
    if args.list {
        for t in &targets {
            println!("{}", t.name);
        }
        return Ok(true);
    }
    for name in &args.target {
        if !targets.iter().any(|t| t.name == name) {
            anyhow::bail!("--target {name}: no such parser (see --list)");
        }
    }
    if let Some(s) = args.seconds
        && !(s.is_finite() && s > 0.0 && s < 1e6)
    {
        anyhow::bail!("--seconds {s}: expected a positive number of seconds below 10⁶");
    }
    let budget = Budget {
        cases: args.cases,
        time: args.seconds.map(Duration::from_secs_f64),
        per_case_limit: Duration::from_millis(args.limit_ms),
        seed: args.seed,
    };
    let mut docs = Vec::new();
    let mut clean = true;
    if !args.json {
        println!(
            "{:<18} {:>10} {:>10} {:>8} {:>10} {:>12} {:>10}",
            "parser", "cases", "accepted", "crashes", "over limit", "slowest [ms]", "size [B]"
        );
    }
    for t in targets.iter().filter(|t| args.target.is_empty() || args.target.iter().any(|n| n == t.name)) {
        let r = fuzz(t, &budget);
        clean &= r.crash_count == 0;
        if let Some(dir) = &args.crashes {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            for (k, c) in r.crashes.iter().enumerate() {
                let p = dir.join(format!("{}-crash-{k}.bin", t.name));
                std::fs::write(&p, &c.input).with_context(|| format!("writing {}", p.display()))?;
            }
            let p = dir.join(format!("{}-slowest.bin", t.name));
            std::fs::write(&p, &r.slowest_input).with_context(|| format!("writing {}", p.display()))?;
        }
        let slowest_ms = r.slowest.as_secs_f64() * 1e3;
        if args.json {
            docs.push(json!({
                "parser": r.target,
                "cases": r.cases,
                "accepted": r.accepted,
                "crashes": r.crash_count,
                "crash_messages": r.crashes.iter().map(|c| c.message.clone()).collect::<Vec<_>>(),
                "over_limit": r.over_limit,
                "slowest_ms": slowest_ms,
                "slowest_bytes": r.slowest_len,
                "elapsed_s": r.elapsed.as_secs_f64(),
            }));
        } else {
            println!(
                "{:<18} {:>10} {:>10} {:>8} {:>10} {:>12.2} {:>10}",
                r.target, r.cases, r.accepted, r.crash_count, r.over_limit, slowest_ms, r.slowest_len
            );
            for c in &r.crashes {
                println!("  crash: {}", c.message);
            }
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&json!({"seed": args.seed, "parsers": docs}))?);
    }
    Ok(clean)
}
