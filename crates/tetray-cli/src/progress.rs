//! What `tetray render` shows while it works: on a terminal, a bar of frames done with the rate and the
//! time left (indicatif), the frame in progress's percentage beside it; elsewhere (a pipe, a log file) no
//! bar, only a line per 10 % of each frame of a megapixel or more and a line per file written. `--quiet`
//! shows nothing.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Progress over the frames of one render.
pub struct Progress {
    bar: Option<ProgressBar>,
    quiet: bool,
    frames: u64,
    /// The last 10 % step printed for the frame in progress (without a bar).
    last_percent: AtomicUsize,
}

impl Progress {
    /// Progress over `frames` frames: a bar when stderr is a terminal and not `quiet`.
    pub fn new(frames: u64, quiet: bool) -> Progress {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let bar = ProgressBar::with_draw_target(Some(frames), ProgressDrawTarget::stderr());
            // The template is a constant: it parses.
            let style = ProgressStyle::with_template("{bar:30} {pos}/{len} frames  {per_sec:.dim}  {eta} left  {msg}")
                .expect("a valid template");
            bar.set_style(style);
            bar
        });
        Progress { bar, quiet, frames, last_percent: AtomicUsize::new(0) }
    }

    /// Frame `frame` (from 0) has started.
    pub fn start_frame(&self) {
        self.last_percent.store(0, Ordering::Relaxed);
        if let Some(bar) = &self.bar {
            bar.set_message("");
        }
    }

    /// `done` of `total` tiles of frame `frame` are rendered; `large` frames (a megapixel or more) say it
    /// also without a terminal.
    pub fn tiles(&self, frame: u64, done: usize, total: usize, large: bool) {
        let percent = 100 * done / total.max(1);
        if percent < self.last_percent.load(Ordering::Relaxed) + 10 {
            return;
        }
        self.last_percent.store(percent, Ordering::Relaxed);
        match &self.bar {
            Some(bar) => bar.set_message(format!("frame {}: {percent}%", frame + 1)),
            None if large && !self.quiet => eprintln!("frame {}/{}: {percent:3}%", frame + 1, self.frames),
            None => {}
        }
    }

    /// A frame is done.
    pub fn frame_done(&self) {
        if let Some(bar) = &self.bar {
            bar.inc(1);
        }
    }

    /// A line on stderr (above the bar, which stays), unless quiet.
    pub fn note(&self, line: &str) {
        match &self.bar {
            Some(bar) => bar.println(line),
            None if !self.quiet => eprintln!("{line}"),
            None => {}
        }
    }

    /// A line on stdout (the statistics), printed above the bar, which stays.
    pub fn note_stdout(&self, line: &str) {
        match &self.bar {
            Some(bar) => bar.suspend(|| println!("{line}")),
            None => println!("{line}"),
        }
    }

    /// Takes the bar off the terminal.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}
