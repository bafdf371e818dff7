//! The statistics of `--stats` and `--stats-json`: the columns of the paper's Table 2 (resolution, active
//! pixels, Prep I, Prep II, ray casting, memory) plus the robustness counters and the walk's throughput.

use std::path::Path;
use std::time::Duration;
use tetray::{RenderSettings, Rendered, Scene};

/// The step of a series a frame shows (`tetray render --time`).
pub struct StepRow {
    pub index: usize,
    pub label: String,
    pub time: Option<f64>,
    /// The step shares the previous step's points and cells: Prep I was kept, only the field replaced.
    pub prep1_reused: bool,
}

/// One frame's row.
pub struct FrameRow {
    pub dataset: String,
    pub output: String,
    pub width: u32,
    pub height: u32,
    pub read: Duration,
    /// Prep I's spatial reordering (zero with --no-reorder).
    pub reorder: Duration,
    pub connectivity: Duration,
    pub prep2: Duration,
    pub ray_casting: Duration,
    pub active_pixels: u64,
    pub cell_steps: u64,
    pub exact_rays: u64,
    pub tie_rays: u64,
    pub planar_rays: u64,
    pub failed_rays: u64,
    pub nan_segments: u64,
    pub visible_boundary_faces: usize,
    pub entries: usize,
    pub frame_bytes: usize,
    pub peak_rss: Option<u64>,
    pub threads: usize,
    pub integrator: String,
    /// The series step, with `--time`.
    pub step: Option<StepRow>,
}

fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}

impl FrameRow {
    pub fn new(
        dataset: &str,
        scene: &Scene,
        read: Duration,
        reorder: Duration,
        settings: &RenderSettings,
        r: &Rendered,
        output: &Path,
    ) -> Self {
        let s = &r.stats;
        FrameRow {
            dataset: dataset.to_string(),
            output: output.display().to_string(),
            width: settings.size.width,
            height: settings.size.height,
            read,
            reorder,
            connectivity: scene.connectivity_time,
            prep2: s.prep2,
            ray_casting: s.ray_casting,
            active_pixels: s.rays.active_pixels,
            cell_steps: s.rays.cell_steps,
            exact_rays: s.rays.exact_rays,
            tie_rays: s.rays.tie_rays,
            planar_rays: s.rays.planar_rays,
            failed_rays: s.rays.failed_rays,
            nan_segments: s.rays.nan_segments,
            visible_boundary_faces: s.visible_boundary_faces,
            entries: s.entry_count,
            frame_bytes: s.frame_bytes,
            peak_rss: tetray::memory::peak_rss_bytes(),
            threads: rayon::current_num_threads(),
            integrator: format!("{:?}", settings.options.integrator).to_lowercase(),
            step: None,
        }
    }

    /// Cell steps per second per thread during ray casting.
    pub fn steps_per_second_per_core(&self) -> f64 {
        self.cell_steps as f64 / secs(self.ray_casting).max(1e-9) / self.threads as f64
    }

    pub fn table_line(&self) -> String {
        format!(
            "{:<28} {:>9} {:>8} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>9.1} {:>6} {:>6} {:>6} {:>6} {:>8} {:>11} {:>8.2}",
            truncate(&self.dataset, 28),
            format!("{}x{}", self.width, self.height),
            self.active_pixels,
            secs(self.read),
            secs(self.reorder + self.connectivity),
            secs(self.prep2),
            secs(self.ray_casting),
            self.peak_rss.map(|b| b as f64 / 1048576.0).unwrap_or(f64::NAN),
            self.tie_rays,
            self.exact_rays,
            self.planar_rays,
            self.failed_rays,
            self.nan_segments,
            self.cell_steps,
            self.steps_per_second_per_core() / 1e6,
        )
    }
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let tail: String = s.chars().rev().take(n - 1).collect::<Vec<_>>().into_iter().rev().collect();
        format!("…{tail}")
    }
}

pub fn header() -> String {
    format!(
        "{:<28} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9} {:>6} {:>6} {:>6} {:>6} {:>8} {:>11} {:>8}\n{}",
        "dataset",
        "res",
        "active",
        "read s",
        "prepI s",
        "prepII s",
        "R.C. s",
        "peak MB",
        "ties",
        "exact",
        "planar",
        "failed",
        "nan",
        "cell steps",
        "Msteps/s",
        "(prep I = read + reorder + connectivity, the prepI column the last two; ties/exact/planar/failed count rays; nan counts cell segments skipped \
         (transparent) for a NaN scalar; Msteps/s is per thread)"
    )
}

pub fn footer(scene: &Scene, rows: &[FrameRow]) -> String {
    let tets = scene.mesh.tets().len() as f64;
    let mesh = scene.mesh.memory_bytes() as f64;
    let topo = scene.topology.memory_bytes() as f64;
    let frame = rows.last().map(|r| r.frame_bytes).unwrap_or(0) as f64;
    format!(
        "engine memory: mesh {:.1} B/tet + topology {:.1} B/tet = {:.1} B/tet ({:.1} MB); per frame {:.1} MB ({} visible boundary faces, {} entries); {} tets, {} threads, {} integrator",
        mesh / tets,
        topo / tets,
        (mesh + topo) / tets,
        (mesh + topo) / 1048576.0,
        frame / 1048576.0,
        rows.last().map(|r| r.visible_boundary_faces).unwrap_or(0),
        rows.last().map(|r| r.entries).unwrap_or(0),
        scene.mesh.tets().len(),
        rows.first().map(|r| r.threads).unwrap_or(0),
        rows.first().map(|r| r.integrator.as_str()).unwrap_or("")
    )
}

/// Which of `steps` steps reused Prep I (`reused`: their indices), for `--stats`.
pub fn reuse_line(steps: usize, reused: &[usize]) -> String {
    let list: Vec<String> = reused.iter().map(|i| i.to_string()).collect();
    match reused.len() {
        0 => format!("Prep I: done for each of the {steps} steps (no two consecutive steps share their geometry)"),
        n => format!(
            "Prep I: reused for {n} of {steps} steps (same points and cells as the step before: {})",
            list.join(", ")
        ),
    }
}

fn json_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out += "\\\"",
            '\\' => out += "\\\\",
            c if (c as u32) < 0x20 => out += &format!("\\u{:04x}", c as u32),
            c => out.push(c),
        }
    }
    out + "\""
}

/// The statistics as JSON; `warnings` are the reader's and Prep I's (without the file's name).
pub fn to_json(scene: &Scene, rows: &[FrameRow], warnings: &[String]) -> String {
    let frames: Vec<String> = rows
        .iter()
        .map(|r| {
            format!(
                "    {{\"output\": {}, \"width\": {}, \"height\": {}, \"active_pixels\": {}, \"read_s\": {}, \"reorder_s\": {}, \"connectivity_s\": {}, \"prep2_s\": {}, \"ray_casting_s\": {}, \"cell_steps\": {}, \"steps_per_second_per_core\": {}, \"tie_rays\": {}, \"exact_rays\": {}, \"planar_rays\": {}, \"failed_rays\": {}, \"nan_segments\": {}, \"visible_boundary_faces\": {}, \"entries\": {}, \"frame_bytes\": {}, \"peak_rss_bytes\": {}, \"threads\": {}, \"integrator\": {}{}}}",
                json_string(&r.output),
                r.width,
                r.height,
                r.active_pixels,
                secs(r.read),
                secs(r.reorder),
                secs(r.connectivity),
                secs(r.prep2),
                secs(r.ray_casting),
                r.cell_steps,
                r.steps_per_second_per_core(),
                r.tie_rays,
                r.exact_rays,
                r.planar_rays,
                r.failed_rays,
                r.nan_segments,
                r.visible_boundary_faces,
                r.entries,
                r.frame_bytes,
                r.peak_rss.map(|b| b.to_string()).unwrap_or("null".into()),
                r.threads,
                json_string(&r.integrator),
                r.step.as_ref().map_or(String::new(), |s| format!(
                    ", \"step\": {}, \"step_label\": {}, \"time\": {}, \"prep1_reused\": {}",
                    s.index,
                    json_string(&s.label),
                    s.time.filter(|t| t.is_finite()).map_or("null".to_string(), |t| t.to_string()),
                    s.prep1_reused
                )),
            )
        })
        .collect();
    let tets = scene.mesh.tets().len();
    format!(
        "{{\n  \"dataset\": {},\n  \"warnings\": [{}],\n  \"points\": {},\n  \"tets\": {},\n  \"boundary_faces\": {},\n  \"mesh_bytes\": {},\n  \"topology_bytes\": {},\n  \"bytes_per_tet\": {},\n  \"frames\": [\n{}\n  ]\n}}\n",
        json_string(rows.first().map(|r| r.dataset.as_str()).unwrap_or("")),
        warnings.iter().map(|w| json_string(w)).collect::<Vec<_>>().join(", "),
        scene.mesh.points().len(),
        tets,
        scene.topology.boundary_faces().len(),
        scene.mesh.memory_bytes(),
        scene.topology.memory_bytes(),
        scene.bytes_per_tet(),
        frames.join(",\n")
    )
}
