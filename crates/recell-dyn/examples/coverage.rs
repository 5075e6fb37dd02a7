//! Coverage study of the identification's 95 % intervals: the bundled
//! synthetic runs (IN1–IN3, generated with Table 3.6's values under the
//! dissertation's conditions) are measured with N noise seeds and
//! identified from Table 3.5's initial guess; for every parameter the study
//! counts the seeds whose interval holds the truth.
//!
//! `cargo run --release -p recell-dyn --example coverage -- [SEEDS] [STARTS] [--with-excitation]`
//! (defaults 20 seeds, 2 starts). `--with-excitation` adds the designed runs
//! ON1 and SN1 to the estimation runs. Prints a Markdown table.

use recell_dyn::generate::{
    GeneratorOptions, TABLE_3_6, estimation_scenarios, excitation_scenarios, synthetic_runs, with_table_3_6,
};
use recell_dyn::identify::{Determination, IdentifyOptions, Problem, identify};
use recell_dyn::{BaseModel, BaseParams, ParamId};
use recell_kin::rnea::ArmInertials;
use recell_kin::ur5e;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let numbers: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let seeds = numbers.first().copied().unwrap_or(20);
    let starts = numbers.get(1).copied().unwrap_or(2);
    let with_excitation = args.iter().any(|a| a == "--with-excitation");
    let base = BaseParams::bundled("mir250")?;
    let truth = with_table_3_6(&base);
    let model = BaseModel::new(base.clone())?;
    let (chain, inertials) = (ur5e(), ArmInertials::ur5e());
    let mut scenarios = estimation_scenarios();
    if with_excitation {
        scenarios.extend(excitation_scenarios());
    }
    let ids: Vec<ParamId> = TABLE_3_6.iter().map(|(id, _)| *id).collect();
    let initial: Vec<f64> = ids.iter().map(|id| base.get(*id)).collect();
    let names: Vec<&str> = ids.iter().map(|id| id.name()).collect();
    println!(
        "runs: {}; {seeds} seeds, {starts} starts\n",
        scenarios.iter().map(|(_, s)| s.name).collect::<Vec<_>>().join(", ")
    );
    println!("| seed | {} | starts agree | s |", names.join(" | "));
    println!("|---|{}---|---|", "---|".repeat(names.len()));
    let mut covered = vec![0usize; ids.len()];
    let mut worst_rel = vec![0.0_f64; ids.len()];
    let mut half_widths = vec![Vec::new(); ids.len()];
    let mut levels = vec![[0usize; 3]; ids.len()];
    let mut agree = 0;
    let started = std::time::Instant::now();
    for seed in 1..=seeds as u64 {
        let t0 = std::time::Instant::now();
        let opts = GeneratorOptions { seed, ..GeneratorOptions::default() };
        let runs = synthetic_runs(&truth, &scenarios, Some((&chain, &inertials)), &opts, &model)?;
        let problem = Problem {
            base: base.clone(),
            ids: ids.clone(),
            runs: &runs,
            options: IdentifyOptions { starts, seed, ..IdentifyOptions::default() },
        };
        let est = identify(&problem, &initial, &|_, _, _| {})?;
        let mut cells = Vec::new();
        for (i, p) in est.params.iter().enumerate() {
            let want = truth.get(ids[i]);
            let inside = p.ci95[0] <= want && want <= p.ci95[1];
            covered[i] += usize::from(inside);
            worst_rel[i] = worst_rel[i].max(((p.value - want) / want).abs());
            half_widths[i].push(0.5 * (p.ci95[1] - p.ci95[0]) / p.value);
            levels[i][match p.determined {
                Determination::Well => 0,
                Determination::Poorly => 1,
                Determination::Not => 2,
            }] += 1;
            cells.push(format!(
                "{:.4} [{:.4}, {:.4}]{}",
                p.value,
                p.ci95[0],
                p.ci95[1],
                if inside { "" } else { " **miss**" }
            ));
        }
        agree += usize::from(est.starts_agree);
        println!("| {seed} | {} | {} | {:.1} |", cells.join(" | "), est.starts_agree, t0.elapsed().as_secs_f64());
    }
    println!(
        "\n| parameter | truth | coverage | worst relative error | median relative 95 % half-width | well / poorly / not determined |"
    );
    println!("|---|---|---|---|---|---|");
    for (i, name) in names.iter().enumerate() {
        let mut h = half_widths[i].clone();
        h.sort_by(f64::total_cmp);
        println!(
            "| {name} | {} | {}/{seeds} ({:.0} %) | {:.3} % | ±{:.2} % | {} / {} / {} |",
            truth.get(ids[i]),
            covered[i],
            100.0 * covered[i] as f64 / seeds as f64,
            100.0 * worst_rel[i],
            100.0 * h[h.len() / 2],
            levels[i][0],
            levels[i][1],
            levels[i][2]
        );
    }
    println!(
        "\nstarts agreed on {agree}/{seeds} seeds; {:.0} s in all ({:.1} s per seed)",
        started.elapsed().as_secs_f64(),
        started.elapsed().as_secs_f64() / seeds as f64
    );
    Ok(())
}
