//! The time steps an animation renders: `--time all|A:B|i,j,k` over a series ([`tetray_io::series`]),
//! read one step ahead on a background thread so that reading overlaps rendering.

use crate::interrupt::{self, Interrupted};
use crate::{fail, CliError};
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver};
use std::time::{Duration, Instant};
use tetray::Mesh;
use tetray_io::series::{GeometryKey, Series, SeriesOptions};

/// Which steps `--time` selects, as step indices (from 0, in the series' order).
///
/// `all`; `A:B` (A to B, both included; `A:` to the last, `:B` from the first); `i,j,k` (a list, in the
/// order given).
pub fn parse_time_spec(spec: &str, steps: usize) -> Result<Vec<usize>, CliError> {
    let bad = |why: String| {
        fail(format!("--time {spec}: {why} (give all, A:B, A:, :B or a list i,j,k of step indices from 0)"))
    };
    if steps == 0 {
        return Err(fail("the series has no steps"));
    }
    let last = steps - 1;
    let index = |t: &str| -> Result<usize, CliError> {
        let i: usize = t.trim().parse().map_err(|_| bad(format!("'{}' is not a step index", t.trim())))?;
        if i > last {
            return Err(bad(format!("step {i} is past the last step, {last} ({steps} steps)")));
        }
        Ok(i)
    };
    let spec_trimmed = spec.trim();
    if spec_trimmed.eq_ignore_ascii_case("all") {
        return Ok((0..steps).collect());
    }
    if let Some((a, b)) = spec_trimmed.split_once(':') {
        let a = if a.trim().is_empty() { 0 } else { index(a)? };
        let b = if b.trim().is_empty() { last } else { index(b)? };
        if a > b {
            return Err(bad(format!("the range {a}:{b} is empty")));
        }
        return Ok((a..=b).collect());
    }
    spec_trimmed.split(',').map(index).collect()
}

/// A step as read: the mesh, its geometry's key (to tell whether Prep I can be kept), the reader's
/// warnings and how long it took.
pub struct ReadStep {
    pub index: usize,
    pub mesh: Mesh,
    pub geometry: GeometryKey,
    pub warnings: Vec<String>,
    pub read_time: Duration,
}

/// A series opened for `--time`, with the steps chosen.
pub struct SelectedSteps {
    pub series: Series,
    pub name: String,
    /// Step indices in the order they are rendered.
    pub selected: Vec<usize>,
}

impl SelectedSteps {
    /// Opens the series `spec` and selects the steps of `time` (see [`parse_time_spec`]).
    pub fn open(spec: &Path, q: Option<&Path>, piece: Option<usize>, time: &str) -> Result<SelectedSteps, CliError> {
        let options = SeriesOptions { piece, q_file: q.map(Path::to_path_buf) };
        let series = Series::open(spec, &options)?;
        let selected = parse_time_spec(time, series.steps().len())?;
        Ok(SelectedSteps { series, name: spec.display().to_string(), selected })
    }

    /// The step's label and time, for messages and statistics.
    pub fn describe(&self, index: usize) -> (String, Option<f64>) {
        let step = &self.series.steps()[index];
        (step.label.clone(), step.time)
    }

    /// Reads step `index` (stopped by Ctrl-C).
    pub fn read(&self, index: usize) -> Result<ReadStep, CliError> {
        let start = Instant::now();
        let (mesh, report) = self.series.read_step(index, &interrupt::INTERRUPTED).map_err(|e| {
            if e.cancelled {
                Box::new(Interrupted) as CliError
            } else {
                e.into()
            }
        })?;
        let geometry = GeometryKey::of(&mesh);
        Ok(ReadStep { index, mesh, geometry, warnings: report.warnings, read_time: start.elapsed() })
    }

    /// The finite range of `field` over the selected steps, reading them one at a time (none is kept);
    /// `first` is the first step, already read. Steps without a finite value of it add nothing.
    pub fn field_range(&self, field: &str, first: &Mesh) -> Result<Option<(f64, f64)>, CliError> {
        let of = |mesh: &Mesh, index: usize| -> Result<Option<(f64, f64)>, CliError> {
            match mesh.field(field) {
                Ok(f) => Ok(f.finite_range()),
                Err(e) => Err(fail(format!("{}: step {}: {e}", self.name, self.describe(index).0))),
            }
        };
        let mut range = of(first, self.selected[0])?;
        for &index in &self.selected[1..] {
            let step = self.read(index)?;
            if let Some((lo, hi)) = of(&step.mesh, index)? {
                range = Some(range.map_or((lo, hi), |(a, b)| (a.min(lo), b.max(hi))));
            }
        }
        Ok(range)
    }

    /// Reads `indices` in order on a background thread, one step ahead of the receiver: the thread
    /// blocks until the step it read is taken, and stops once the receiver is dropped.
    pub fn read_ahead<'scope>(
        &'scope self,
        scope: &'scope std::thread::Scope<'scope, '_>,
        indices: Vec<usize>,
    ) -> Receiver<Result<ReadStep, CliError>> {
        // Capacity 0: a rendezvous, so at most one step waits beside the one being rendered.
        let (send, receive) = sync_channel(0);
        scope.spawn(move || {
            for index in indices {
                let step = self.read(index);
                let failed = step.is_err();
                if send.send(step).is_err() || failed {
                    break;
                }
            }
        });
        receive
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_specs_select_steps_or_explain() {
        assert_eq!(parse_time_spec("all", 4).unwrap(), [0, 1, 2, 3]);
        assert_eq!(parse_time_spec("1:2", 4).unwrap(), [1, 2]);
        assert_eq!(parse_time_spec("2:", 4).unwrap(), [2, 3]);
        assert_eq!(parse_time_spec(":1", 4).unwrap(), [0, 1]);
        assert_eq!(parse_time_spec("3,0, 2", 4).unwrap(), [3, 0, 2]);
        assert_eq!(parse_time_spec("2", 4).unwrap(), [2]);
        for (spec, says) in [("4", "past the last step, 3"), ("3:1", "empty"), ("x", "'x' is not"), ("1,,2", "''")] {
            let e = parse_time_spec(spec, 4).unwrap_err().to_string();
            assert!(e.contains(says) && e.contains(&format!("--time {spec}")), "{spec}: {e}");
        }
    }
}
