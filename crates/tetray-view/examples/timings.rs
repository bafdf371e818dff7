//! Frame times of the viewer, measured through a [`Session`] (no network): the coarse frame of an
//! interacting state, the refining frames and the final frame of a still state, against the engine's
//! plain (non-progressive) and progressive renders of the same settings.
//!
//! `cargo run -p tetray-view --release --example timings -- [--frames N] [MESH [Q_FILE]] [SIZE]`
//! (default: the default dataset at 512x512; e.g. `/work/shared/data/blunt_fin/bluntfinxyz.bin
//! /work/shared/data/blunt_fin/bluntfinq.bin 1024`).

use serde_json::{json, Value};
use std::path::PathBuf;
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tetray::frame::ImageSize;
use tetray::render::RenderControl;
use tetray_view::{encode, Model, Outgoing, Session};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut frames = 5;
    if let Some(i) = args.iter().position(|a| a == "--frames") {
        frames = args[i + 1].parse()?;
        args.drain(i..i + 2);
    }
    let size: u32 = match args.last().and_then(|a| a.parse().ok()) {
        Some(s) => {
            args.pop();
            s
        }
        None => 512,
    };
    let (mesh, name) = match args.first() {
        Some(path) => {
            let options = tetray_io::ReadOptions { q_file: args.get(1).map(PathBuf::from) };
            (tetray_io::read(path.as_ref(), &options)?, path.clone())
        }
        None => (tetray::structured::default_dataset(), "default dataset".to_string()),
    };
    let size = ImageSize { width: size, height: size };
    let start = Instant::now();
    let model = Arc::new(Model::with_default_view(mesh, name.clone(), size)?);
    println!(
        "{name}: {} tets, Prep I {:.3} s, {} threads",
        model.mesh().tets().len(),
        start.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );

    let (tx, rx) = mpsc::channel();
    let tx = Mutex::new(tx);
    let session = Session::new(model.clone(), Box::new(move |m| drop(tx.lock().unwrap().send(m))));
    let _hello = rx.recv()?;
    let mut seq = 0;
    let next_frame = |timeout: Duration| -> Option<Value> {
        match rx.recv_timeout(timeout).ok()? {
            Outgoing::Binary(b) => Some(encode::open_envelope(&b).expect("an envelope").0),
            Outgoing::Text(t) => panic!("{t}"),
        }
    };
    let state = model.initial_state().clone();
    // The engine alone, plain and progressive, in the same rounds as the session (the load drifts).
    let resolved = state.resolve(model.mesh())?;
    let render = |progressive: bool| {
        let mut settings = resolved.settings.clone();
        settings.options.progressive = progressive;
        let r = model.scene().render(&settings, RenderControl::default()).unwrap();
        ((r.stats.prep2 + r.stats.ray_casting).as_secs_f64() * 1e3, r.image)
    };
    let (mut plain, mut progressive, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    let (mut coarse_ms, mut coarse_latency, mut strides) = (Vec::new(), Vec::new(), Vec::new());
    let (mut final_ms, mut final_latency, mut first_refining) = (Vec::new(), Vec::new(), Vec::new());
    for frame in 0..frames + 1 {
        // A drag: a few interacting states, then the still one.
        for step in 0..4 {
            seq += 1;
            let mut s = state.clone();
            s.camera.position[0] += 1e-3 * (frame * 4 + step) as f64;
            session.handle_text(
                &json!({"type": "state", "seq": seq, "state": s.to_value(), "interacting": true}).to_string(),
            );
            let h = next_frame(Duration::from_secs(60)).expect("a coarse frame");
            session.handle_text(&json!({"type": "ack", "seq": h["seq"]}).to_string());
            if frame > 0 {
                coarse_ms.push(h["render_ms"].as_f64().unwrap());
                coarse_latency.push(h["latency_ms"].as_f64().unwrap());
                strides.push(h["stride"].as_u64().unwrap());
            }
        }
        seq += 1;
        session.handle_text(&json!({"type": "state", "seq": seq, "state": state.to_value()}).to_string());
        loop {
            let h = next_frame(Duration::from_secs(120)).expect("frames");
            session.handle_text(&json!({"type": "ack", "seq": h["seq"]}).to_string());
            if frame > 0 && h["quality"] == "refining" && h["stride"] == 8 {
                first_refining.push(h["latency_ms"].as_f64().unwrap());
            }
            if h["final"] == true {
                if frame > 0 {
                    final_ms.push(h["render_ms"].as_f64().unwrap());
                    final_latency.push(h["latency_ms"].as_f64().unwrap());
                }
                break;
            }
        }
        if frame > 0 {
            let (a, image_a) = render(false);
            let (b, image_b) = render(true);
            assert!(image_a == image_b, "the progressive image differs from the plain one");
            plain.push(a);
            progressive.push(b);
            ratios.push(b / a);
        }
    }
    println!("size {}x{}, median of {frames}", size.width, size.height);
    println!(
        "coarse frame: render {:.1} ms, latency {:.1} ms, strides {:?}",
        median(coarse_ms),
        median(coarse_latency),
        strides
    );
    println!("first refining frame (stride 8): latency {:.1} ms", median(first_refining));
    println!(
        "final frame: render {:.1} ms, latency {:.1} ms (incl. refining frames and PNG)",
        median(final_ms),
        median(final_latency)
    );
    println!(
        "engine alone: plain {:.1} ms, progressive {:.1} ms, progressive / plain {:.3} (median of pairs; images equal)",
        median(plain),
        median(progressive),
        median(ratios)
    );
    Ok(())
}
