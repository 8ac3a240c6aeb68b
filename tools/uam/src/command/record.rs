//! `uam record`: the flight recorder from the command line, the same code
//! as the `uam-recorder` unit ([`uam_recorder::service::run`]); and
//! `uam record --recover FILE` for a file whose recorder was killed.

use std::path::PathBuf;

use uam_runtime::CommonArgs;

/// Arguments of `uam record`.
#[derive(clap::Args, Debug)]
pub struct RecordArgs {
    /// The stack to record and the airframe whose `[recorder]` table applies.
    #[command(flatten)]
    pub common: CommonArgs,
    /// Folder of the recordings (default: `recorder.dir`); files are split
    /// and kept within the budget as the unit does.
    #[arg(long, value_name = "DIR", conflicts_with = "out")]
    pub dir: Option<PathBuf>,
    /// Record into this one file, never split.
    #[arg(long, short, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Stop after this many seconds (default: Ctrl-C or SIGTERM).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Rewrite a recording that was never closed (a killed recorder, a
    /// power cut) as a whole file, `FILE.recovered.mcap` or `--out`.
    #[arg(long, value_name = "FILE")]
    pub recover: Option<PathBuf>,
}

/// Runs `uam record`.
pub fn run(a: RecordArgs) -> anyhow::Result<()> {
    if let Some(input) = &a.recover {
        let out = a
            .out
            .clone()
            .unwrap_or_else(|| input.with_extension("recovered.mcap"));
        if out.exists() {
            anyhow::bail!("--out {}: exists already", out.display());
        }
        let (n, cut) = uam_recorder::recover::recover(input, &out)?;
        match cut {
            Some(why) => println!(
                "{}: {n} messages up to where it was cut ({why}); wrote {}",
                input.display(),
                out.display()
            ),
            None => println!(
                "{}: complete, {n} messages; wrote {}",
                input.display(),
                out.display()
            ),
        }
        return Ok(());
    }
    if let Some(d) = a.duration
        && !(d.is_finite() && d > 0.0)
    {
        anyhow::bail!("--duration {d}: must be > 0");
    }
    let stats = uam_recorder::service::run(
        &a.common,
        &uam_recorder::service::Overrides {
            dir: a.dir,
            file: a.out,
            duration_s: a.duration,
            progress: true,
        },
    )?;
    println!(
        "uam record: {} messages written, {} missing, {} file(s)",
        stats.written(),
        stats.missing(),
        stats.files
    );
    for (topic, t) in &stats.topics {
        if t.lost + t.dropped_behind + t.dropped_disk > 0 {
            println!(
                "  {topic}: lost {} behind {} disk {}",
                t.lost, t.dropped_behind, t.dropped_disk
            );
        }
    }
    Ok(())
}
