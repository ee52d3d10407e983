//! Progress of a long run on stderr: an `indicatif` bar with the elapsed time and an
//! estimate of the time left (ETA = elapsed × (total − done)/done) when stderr is a
//! terminal; otherwise one line at most every [`LOG_EVERY`] (and one at the end) with the
//! label, the fraction done, the message, the elapsed time and the ETA.
//!
//! A [`Progress`] is `Sync`: worker threads may report into it.

#![allow(dead_code)]

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Interval of the one-line reports when stderr is not a terminal.
pub const LOG_EVERY: Duration = Duration::from_secs(10);

/// A set of progress bars drawn together (one per model of a multi-model run).
pub struct Bars {
    multi: MultiProgress,
    terminal: bool,
}

impl Default for Bars {
    fn default() -> Self {
        Self::new()
    }
}

impl Bars {
    /// Bars on stderr: drawn when it is a terminal, logged line by line otherwise.
    pub fn new() -> Bars {
        let terminal = std::io::stderr().is_terminal();
        let target = if terminal {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        };
        Bars {
            multi: MultiProgress::with_draw_target(target),
            terminal,
        }
    }

    /// Bars that draw and log nothing (the ranks other than 0 of an MPI run).
    pub fn hidden() -> Bars {
        Bars {
            multi: MultiProgress::with_draw_target(ProgressDrawTarget::hidden()),
            terminal: true,
        }
    }

    /// A new bar of `total` units, its lines prefixed by `label`.
    pub fn add(&self, label: &str, total: u64) -> Progress {
        let bar = self.multi.add(ProgressBar::new(total.max(1)));
        bar.set_style(style(true));
        bar.set_prefix(label.to_string());
        Progress {
            bar,
            terminal: self.terminal,
            label: label.to_string(),
            start: Instant::now(),
            log: Mutex::new(LogState {
                last: Instant::now(),
                finished: false,
            }),
        }
    }

    /// Prints a line on stdout without tearing the bars.
    pub fn println(&self, line: &str) {
        if self.terminal {
            self.multi.suspend(|| println!("{line}"));
        } else {
            println!("{line}");
        }
    }
}

struct LogState {
    last: Instant,
    finished: bool,
}

/// One bar: a position out of a total, a message.
pub struct Progress {
    bar: ProgressBar,
    terminal: bool,
    label: String,
    start: Instant,
    log: Mutex<LogState>,
}

impl Progress {
    /// A single bar of `total` units on stderr.
    pub fn single(label: &str, total: u64) -> Progress {
        Bars::new().add(label, total)
    }

    /// Prints a line on stdout without tearing the bar.
    pub fn println(&self, line: &str) {
        if self.terminal {
            self.bar.suspend(|| println!("{line}"));
        } else {
            println!("{line}");
        }
    }

    /// Sets the position to `done` units (clamped to the total).
    pub fn set(&self, done: u64) {
        self.bar.set_position(done.min(self.total()));
        self.maybe_log();
    }

    /// Advances the position by `delta` units.
    pub fn inc(&self, delta: u64) {
        self.set(self.bar.position().saturating_add(delta));
    }

    /// The position, units done.
    pub fn position(&self) -> u64 {
        self.bar.position()
    }

    /// The total of units.
    pub fn total(&self) -> u64 {
        self.bar.length().unwrap_or(1)
    }

    /// Sets the message shown after the percentage.
    pub fn message(&self, msg: impl Into<String>) {
        self.bar.set_message(msg.into());
    }

    /// Completes the bar with a last message (and a last line when logging).
    pub fn finish(&self, msg: impl Into<String>) {
        self.bar.set_position(self.total());
        self.close(msg.into(), false);
    }

    /// Stops the bar where it is, e.g. on a failure, with a last message.
    pub fn abandon(&self, msg: impl Into<String>) {
        self.close(msg.into(), true);
    }

    fn close(&self, msg: String, stopped: bool) {
        self.bar.set_message(msg);
        if self.terminal {
            if stopped {
                // No ETA for a run that will not go on.
                self.bar.set_style(style(false));
            }
            self.bar.abandon();
        } else {
            let mut log = self.log.lock().unwrap_or_else(|e| e.into_inner());
            if !log.finished {
                log.finished = true;
                eprintln!("{}", self.line(!stopped));
            }
        }
    }

    fn maybe_log(&self) {
        if self.terminal {
            return;
        }
        let mut log = self.log.lock().unwrap_or_else(|e| e.into_inner());
        if log.finished || log.last.elapsed() < LOG_EVERY {
            return;
        }
        log.last = Instant::now();
        eprintln!("{}", self.line(true));
    }

    /// `label: 42% msg (1:05 elapsed, ETA 1:30)`, or `(1:05 elapsed, stopped)`.
    fn line(&self, going_on: bool) -> String {
        let (done, total) = (self.bar.position(), self.total());
        let elapsed = self.start.elapsed();
        let eta = if !going_on {
            "stopped".to_string()
        } else if done == 0 {
            "ETA ?".to_string()
        } else if done >= total {
            format!("ETA {}", clock(Duration::ZERO))
        } else {
            format!(
                "ETA {}",
                clock(elapsed.mul_f64((total - done) as f64 / done as f64))
            )
        };
        format!(
            "{}: {:>3}% {} ({} elapsed, {eta})",
            self.label,
            100 * done / total.max(1),
            self.bar.message(),
            clock(elapsed)
        )
    }
}

/// The bar: label, bar, percentage, message, elapsed time and (`eta`) the ETA.
fn style(eta: bool) -> ProgressStyle {
    let template = if eta {
        "{prefix:<26} [{bar:32}] {percent:>3}% {msg}  ({elapsed} elapsed, ETA {eta})"
    } else {
        "{prefix:<26} [{bar:32}] {percent:>3}% {msg}  ({elapsed} elapsed)"
    };
    ProgressStyle::with_template(template)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ")
}

/// `m:ss`, or `h:mm:ss` from an hour on.
fn clock(d: Duration) -> String {
    let s = d.as_secs();
    if s >= 3600 {
        format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
    } else {
        format!("{}:{:02}", s / 60, s % 60)
    }
}
