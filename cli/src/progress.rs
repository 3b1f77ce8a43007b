//! Progress of long work: a bar on a terminal; elsewhere (nohup, CI, a pipe) a plain line on
//! stderr at every tenth of the work and at its end, so a log shows that a run is alive.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;

/// Reports `done / total` of one stage (`training`, `labelling sl`, ...) with a message.
pub struct Progress {
    stage: String,
    unit: &'static str,
    bar: Option<ProgressBar>,
    /// The last tenth printed, for the plain lines.
    printed: Mutex<Option<u64>>,
}

impl Progress {
    /// A report of `stage` counting `unit`s (`steps`, `keyframes`); a bar where stderr is a
    /// terminal.
    pub fn new(stage: &str, unit: &'static str) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            ProgressBar::new(0).with_style(
                ProgressStyle::with_template(&format!(
                    "{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit}, {{per_sec}}, ETA {{eta}}"
                ))
                .expect("valid template")
                .progress_chars("=> "),
            )
        });
        if let Some(bar) = &bar {
            bar.set_message(stage.to_string());
        }
        Progress {
            stage: stage.into(),
            unit,
            bar,
            printed: Mutex::new(None),
        }
    }

    /// `done` of `total` units are finished; `message` says how it goes (e.g. the loss).
    pub fn at(&self, done: usize, total: usize, message: &str) {
        match &self.bar {
            Some(bar) => {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
                if !message.is_empty() {
                    bar.set_message(format!("{}: {message}", self.stage));
                }
            }
            None => {
                let tenth = (done * 10 / total.max(1)) as u64;
                let mut printed = self.printed.lock().expect("not poisoned");
                if *printed != Some(tenth) || done == total {
                    if *printed == Some(10) {
                        return;
                    }
                    *printed = Some(tenth);
                    let sep = if message.is_empty() { "" } else { ", " };
                    eprintln!("{}: {done}/{total} {}{sep}{message}", self.stage, self.unit);
                }
            }
        }
    }

    /// The work is done: the bar goes away.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
