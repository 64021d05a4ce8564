//! Progress on stderr for long runs: shown only when stderr is a terminal, only once a run has
//! taken about a second, and never with `--quiet`.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

pub struct Progress {
    bar: Option<ProgressBar>,
    started: Instant,
    enabled: bool,
    length: u64,
    unit: &'static str,
}

impl Progress {
    /// `length` units of work (iterations, seeds), `quiet` from the command line.
    pub fn new(length: u64, unit: &'static str, quiet: bool) -> Progress {
        Progress {
            bar: None,
            started: Instant::now(),
            enabled: !quiet && std::io::stderr().is_terminal(),
            length,
            unit,
        }
    }

    pub fn set(&mut self, done: u64, message: &str) {
        if !self.enabled {
            return;
        }
        if self.bar.is_none() && self.started.elapsed() >= Duration::from_secs(1) {
            let bar =
                ProgressBar::with_draw_target(Some(self.length), ProgressDrawTarget::stderr());
            let template = format!(
                "{{spinner}} {{msg}} [{{bar:40}}] {{pos}}/{{len}} {} ({{elapsed}})",
                self.unit
            );
            bar.set_style(
                ProgressStyle::with_template(&template)
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
            );
            self.bar = Some(bar);
        }
        if let Some(bar) = &self.bar {
            bar.set_position(done);
            bar.set_message(message.to_string());
        }
    }

    pub fn finish(self) {
        if let Some(bar) = self.bar {
            bar.finish_and_clear();
        }
    }
}
