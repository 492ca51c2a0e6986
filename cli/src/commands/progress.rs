//! Progress of a long replay on a terminal: a spinner with the simulated time, on stderr, and
//! nothing at all when stderr is not a terminal.

use std::io::IsTerminal;

use hrc_core::bag::BagError;
use hrc_core::replay::summary::Event;
use hrc_core::replay::{Recorder, record::TickRecord};
use hrc_core::safety::{HumanSide, VoxelGrid};
use indicatif::{ProgressBar, ProgressStyle};

/// Passes everything to `inner` and shows the replay's clock every simulated second.
pub struct Progress<'a> {
    inner: &'a mut dyn Recorder,
    bar: Option<ProgressBar>,
    start_ns: Option<i64>,
    last_s: i64,
}

impl<'a> Progress<'a> {
    pub fn new(inner: &'a mut dyn Recorder, what: &str) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = ProgressBar::new_spinner();
            bar.set_style(
                ProgressStyle::with_template("{spinner} {prefix} {msg} ({elapsed})")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            );
            bar.set_prefix(what.to_owned());
            bar
        });
        Self { inner, bar, start_ns: None, last_s: -1 }
    }
}

impl Drop for Progress<'_> {
    fn drop(&mut self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

impl Recorder for Progress<'_> {
    fn tick(&mut self, tick: &TickRecord<'_>) {
        self.inner.tick(tick);
        if let Some(bar) = &self.bar {
            let start = *self.start_ns.get_or_insert(tick.t_ns);
            let s = (tick.t_ns - start) / 1_000_000_000;
            if s != self.last_s {
                self.last_s = s;
                bar.set_message(format!("{s} s replayed"));
                bar.tick();
            }
        }
    }

    fn map(&mut self, t_ns: i64, map: &VoxelGrid, side: HumanSide) {
        self.inner.map(t_ns, map, side);
    }

    fn sensor_map(&mut self, t_ns: i64, sensor: usize, map: &VoxelGrid) {
        self.inner.sensor_map(t_ns, sensor, map);
    }

    fn event(&mut self, t_ns: i64, event: &Event) {
        self.inner.event(t_ns, event);
    }

    fn finish(&mut self) -> Result<(), BagError> {
        self.inner.finish()
    }
}
