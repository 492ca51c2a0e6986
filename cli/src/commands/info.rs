//! `hrc info`: what a log holds, like `ros2 bag info`.

use std::io::Write;
use std::path::PathBuf;

use hrc_core::bag::{Bag, info};
use serde_json::json;

use super::{print_json, report_problems};
use crate::exit::Outcome;

/// What a log holds, like `ros2 bag info`.
///
/// Storage, files, time span, message count, and per topic the type, encoding, count and rate.
/// BAG is a .mcap file or a rosbag2 directory. Every message is read (not decoded), so the
/// figures are those of what can be read: damaged parts are reported on stderr and the exit
/// code is 3.
///
///   hrc info datasets/bags/demo.mcap
#[derive(Debug, clap::Args)]
pub struct Args {
    bag: PathBuf,
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    let bag = Bag::open(&args.bag)?;
    let i = info(&bag);
    if args.json {
        print_json(&json!({
            "storage": i.storage.name(),
            "files": i.files,
            "size_bytes": i.size_bytes,
            "start_ns": i.start_ns,
            "end_ns": i.end_ns,
            "duration_s": i.duration_s(),
            "message_count": i.message_count,
            "topics": i.topics.iter().map(|t| json!({ "name": t.name, "type": t.type_name, "encoding": t.encoding, "count": t.count, "hz": t.hz })).collect::<Vec<_>>(),
            "problems": i.problems,
            "lost_messages": super::lost_messages(&i.problems),
        }))?;
    } else {
        let mut out = std::io::stdout().lock();
        writeln!(out, "Files:             {}", i.files.join(", "))?;
        writeln!(out, "Storage:           {}", i.storage.name())?;
        writeln!(out, "Size:              {} bytes", i.size_bytes)?;
        writeln!(out, "Duration:          {:.3} s", i.duration_s())?;
        writeln!(out, "Start:             {} ns", i.start_ns)?;
        writeln!(out, "End:               {} ns", i.end_ns)?;
        writeln!(out, "Messages:          {}", i.message_count)?;
        writeln!(out, "Topics:")?;
        for t in &i.topics {
            let ty = if t.type_name.is_empty() { "(no schema)" } else { &t.type_name };
            writeln!(out, "  {:<28} {:<32} {:>9} msgs {:>9.2} Hz  {}", t.name, ty, t.count, t.hz, t.encoding)?;
        }
    }
    Ok(report_problems(&i.problems))
}
