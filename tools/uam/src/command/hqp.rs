//! `uam hqp`: solve and time hierarchical QPs given as JSON.
//!
//! `uam hqp solve FILE.json|-` reads one problem
//! (`{"n": 8, "lower": [...], "upper": [...], "levels": [{"A": [[...]], "b": [...],
//! "C": [[...]], "c_lower": [...], "c_upper": [...]}]}`, matrices row-major,
//! `null` for an absent bound) and prints
//! `{"status": "solved", "x": [...], "levels": [{"residual_norm": r,
//! "active_bounds": [i, ...]}, ...], "solve_time_us": t}`.
//!
//! `uam hqp bench FILE.json [--backend B] [--reps R] [--json]` reads
//! `{"cases": [problem, ...]}`, solves the cases in order as consecutive
//! control cycles with one solver (warm-started from the previous cycle, as
//! the planner does), `R` times over (each repetition starts cold), and
//! prints median, p90, p99 and max wall time per solve and the fallback
//! count; with `--json` one object `{"backend", "solves", "median_us",
//! "p90_us", "p99_us", "max_us", "fallbacks", "residuals": [[r_1, ...] per
//! case]}` (residuals of the last repetition).
//!
//! Bad input (unreadable file, malformed JSON, NaN or infinite numbers,
//! dimension mismatch, lower > upper) exits non-zero with a message naming
//! the problem.

use anyhow::{Context, Result, bail};
use hqp::{BackendKind, Problem, ProblemSpec, Solution, Solver};
use serde_json::json;
use std::io::Read;
use std::path::Path;
use std::time::Instant;

use uam_stats::quantile;

/// HQP commands.
#[derive(clap::Subcommand, Debug)]
pub enum HqpCommand {
    /// Solve one problem given as JSON (a file, or `-` for stdin).
    Solve {
        /// Problem file, or `-` for stdin.
        #[arg(value_name = "FILE.json|-")]
        file: String,
        /// Backend: native, clarabel, weighted or nsb.
        #[arg(long, default_value = "native", value_parser = parse_backend)]
        backend: BackendKind,
    },
    /// Time a sequence of problems solved as consecutive control cycles.
    Bench {
        /// Cases file `{"cases": [problem, ...]}`, or `-` for stdin.
        #[arg(value_name = "FILE.json|-")]
        file: String,
        /// Backend: native, clarabel, weighted or nsb.
        #[arg(long, default_value = "native", value_parser = parse_backend)]
        backend: BackendKind,
        /// Repetitions of the whole sequence.
        #[arg(long, default_value_t = 100)]
        reps: usize,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
}

fn parse_backend(s: &str) -> Result<BackendKind, String> {
    BackendKind::parse(s).ok_or_else(|| {
        format!("unknown backend `{s}` (expected native, clarabel, weighted or nsb)")
    })
}

/// Reads a file, or stdin for `-`.
fn read_input(file: &str) -> Result<String> {
    let mut text = String::new();
    if file == "-" {
        std::io::stdin()
            .read_to_string(&mut text)
            .context("reading stdin")?;
    } else {
        text =
            std::fs::read_to_string(Path::new(file)).with_context(|| format!("reading {file}"))?;
    }
    Ok(text)
}

/// Rejects the non-JSON literals `NaN`, `Infinity` and `-Infinity` with a
/// message that says where they are (JSON has no non-finite numbers; the
/// parser alone would only report "expected value").
fn reject_non_finite(text: &str, what: &str) -> Result<()> {
    let mut in_str = false;
    let mut escape = false;
    let (mut line, mut col) = (1usize, 0usize);
    let bytes = text.as_bytes();
    for (i, &c) in bytes.iter().enumerate() {
        col += 1;
        if c == b'\n' {
            line += 1;
            col = 0;
        }
        if in_str {
            match (escape, c) {
                (true, _) => escape = false,
                (false, b'\\') => escape = true,
                (false, b'"') => in_str = false,
                _ => {}
            }
            continue;
        }
        if c == b'"' {
            in_str = true;
            continue;
        }
        let rest = &bytes[i..];
        let boundary = i == 0 || !bytes[i - 1].is_ascii_alphanumeric();
        for lit in ["NaN", "nan", "Infinity", "inf"] {
            if boundary && rest.starts_with(lit.as_bytes()) {
                bail!(
                    "{what}: non-finite number `{lit}` at line {line} column {col}: \
                     problems must be finite (use null for an absent bound)"
                );
            }
        }
    }
    Ok(())
}

/// Parses and validates one problem from JSON text; `what` names the source
/// in errors.
pub fn parse_problem(text: &str, what: &str) -> Result<Problem> {
    reject_non_finite(text, what)?;
    let spec: ProblemSpec =
        serde_json::from_str(text).with_context(|| format!("{what}: malformed problem JSON"))?;
    Problem::try_from(&spec).with_context(|| format!("{what}: invalid problem"))
}

/// Parses and validates a bench file `{"cases": [problem, ...]}`.
pub fn parse_cases(text: &str, what: &str) -> Result<Vec<Problem>> {
    #[derive(serde::Deserialize)]
    struct Cases {
        cases: Vec<ProblemSpec>,
    }
    reject_non_finite(text, what)?;
    let c: Cases =
        serde_json::from_str(text).with_context(|| format!("{what}: malformed cases JSON"))?;
    if c.cases.is_empty() {
        bail!("{what}: `cases` is empty");
    }
    c.cases
        .iter()
        .enumerate()
        .map(|(i, s)| Problem::try_from(s).with_context(|| format!("{what}: case {i}")))
        .collect()
}

/// The `uam hqp solve` output of a solution.
pub fn solution_json(s: &Solution) -> serde_json::Value {
    json!({
        "status": s.status.as_str(),
        "x": s.x.iter().copied().collect::<Vec<f64>>(),
        "levels": s.levels.iter().map(|l| json!({
            "residual_norm": l.residual_norm,
            "active_bounds": l.active_bounds,
        })).collect::<Vec<_>>(),
        "solve_time_us": s.solve_time.as_secs_f64() * 1e6,
    })
}

/// Timing of a bench run.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchResult {
    /// Backend used.
    pub backend: BackendKind,
    /// Number of solves.
    pub solves: usize,
    /// Median wall time per solve, µs.
    pub median_us: f64,
    /// 90th percentile, µs.
    pub p90_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Maximum, µs.
    pub max_us: f64,
    /// Solves that fell back to clarabel.
    pub fallbacks: u64,
    /// Residual norms per case (last repetition), one entry per level.
    pub residuals: Vec<Vec<f64>>,
}

/// Solves `cases` in order `reps` times with one solver and times each solve.
pub fn bench(cases: &[Problem], backend: BackendKind, reps: usize) -> Result<BenchResult> {
    let mut solver = Solver::new(backend);
    let mut times = Vec::with_capacity(cases.len() * reps.max(1));
    let mut residuals = vec![Vec::new(); cases.len()];
    for _ in 0..reps.max(1) {
        solver.reset();
        for (i, p) in cases.iter().enumerate() {
            let t0 = Instant::now();
            let s = solver.solve(p).with_context(|| format!("case {i}"))?;
            times.push(t0.elapsed().as_secs_f64() * 1e6);
            residuals[i] = s.levels.iter().map(|l| l.residual_norm).collect();
        }
    }
    times.sort_by(f64::total_cmp);
    Ok(BenchResult {
        backend,
        solves: times.len(),
        median_us: quantile(&times, 0.5),
        p90_us: quantile(&times, 0.9),
        p99_us: quantile(&times, 0.99),
        max_us: times.last().copied().unwrap_or(0.0),
        fallbacks: solver.fallbacks(),
        residuals,
    })
}

/// Runs an HQP command.
pub fn run(c: HqpCommand) -> Result<()> {
    match c {
        HqpCommand::Solve { file, backend } => {
            let p = parse_problem(&read_input(&file)?, &file)?;
            let mut solver = Solver::new(backend);
            let s = solver.solve(&p).with_context(|| format!("{file}: solve"))?;
            if s.backend != backend {
                eprintln!("uam: note: solved by {} backend", s.backend.as_str());
            }
            println!("{}", serde_json::to_string(&solution_json(&s))?);
            if s.status == hqp::Status::Failed {
                bail!("{file}: the solve failed");
            }
            Ok(())
        }
        HqpCommand::Bench {
            file,
            backend,
            reps,
            json,
        } => {
            let cases = parse_cases(&read_input(&file)?, &file)?;
            let r = bench(&cases, backend, reps)?;
            if json {
                let v = json!({
                    "backend": r.backend.as_str(),
                    "solves": r.solves,
                    "median_us": r.median_us,
                    "p90_us": r.p90_us,
                    "p99_us": r.p99_us,
                    "max_us": r.max_us,
                    "fallbacks": r.fallbacks,
                    "residuals": r.residuals,
                });
                println!("{}", serde_json::to_string(&v)?);
            } else {
                println!(
                    "{:<10} {:>8} {:>10} {:>10} {:>10} {:>10} {:>9}",
                    "backend", "solves", "median_us", "p90_us", "p99_us", "max_us", "fallbacks"
                );
                println!(
                    "{:<10} {:>8} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>9}",
                    r.backend.as_str(),
                    r.solves,
                    r.median_us,
                    r.p90_us,
                    r.p99_us,
                    r.max_us,
                    r.fallbacks
                );
            }
            Ok(())
        }
    }
}
