//! The viewer through its real transports: HTTP requests on a raw TCP socket and a WebSocket client
//! against a server started in-process on a free port.

#![cfg(feature = "server")]

use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use std::io::{Read, Write};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tetray::frame::ImageSize;
use tetray::state::ViewState;
use tetray_view::encode;
use tetray_view::server::{Server, ServerConfig, ServerHandle};
use tetray_view::Model;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message;

fn mesh() -> tetray::Mesh {
    tetray::structured::default_dataset_with_size([12, 10, 8])
}

fn model() -> Arc<Model> {
    Arc::new(Model::with_default_view(mesh(), "test grid", ImageSize { width: 64, height: 48 }).unwrap())
}

fn start() -> (ServerHandle, Arc<Model>) {
    let model = model();
    let server = Server::bind(model.clone(), ServerConfig::default()).unwrap();
    (server.spawn(), model)
}

/// A GET on a fresh connection; `headers` may override `Host`. Returns (status, head, body).
fn http_get(server: &ServerHandle, path: &str, headers: &[(&str, &str)]) -> (u16, String, Vec<u8>) {
    let mut stream = std::net::TcpStream::connect(server.addr()).unwrap();
    let mut request = format!("GET {path} HTTP/1.1\r\nConnection: close\r\n");
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("host")) {
        request += &format!("Host: 127.0.0.1:{}\r\n", server.addr().port());
    }
    for (k, v) in headers {
        request += &format!("{k}: {v}\r\n");
    }
    request += "\r\n";
    stream.write_all(request.as_bytes()).unwrap();
    let mut response = Vec::new();
    stream.read_to_end(&mut response).unwrap();
    let split = response.windows(4).position(|w| w == b"\r\n\r\n").expect("an HTTP response head");
    let head = String::from_utf8_lossy(&response[..split]).to_string();
    let status = head.split_whitespace().nth(1).unwrap().parse().unwrap();
    let mut body = response[split + 4..].to_vec();
    if head.to_ascii_lowercase().contains("transfer-encoding: chunked") {
        body = dechunk(&body);
    }
    (status, head, body)
}

fn dechunk(mut data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let line_end = data.windows(2).position(|w| w == b"\r\n").unwrap();
        let n = usize::from_str_radix(std::str::from_utf8(&data[..line_end]).unwrap().trim(), 16).unwrap();
        if n == 0 {
            return out;
        }
        out.extend_from_slice(&data[line_end + 2..line_end + 2 + n]);
        data = &data[line_end + 2 + n + 2..];
    }
}

type Socket = tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

enum Incoming {
    Text(Value),
    Binary(Value, Vec<u8>),
}

struct Client {
    socket: Socket,
    hello: Value,
}

async fn connect_with(
    server: &ServerHandle,
    token: Option<&str>,
    origin: Option<&str>,
) -> Result<Socket, tokio_tungstenite::tungstenite::Error> {
    let query = token.map(|t| format!("?token={t}")).unwrap_or_default();
    let mut request = format!("ws://127.0.0.1:{}/ws{query}", server.addr().port()).into_client_request().unwrap();
    if let Some(origin) = origin {
        request.headers_mut().insert("Origin", origin.parse().unwrap());
    }
    Ok(tokio_tungstenite::connect_async(request).await?.0)
}

impl Client {
    async fn connect(server: &ServerHandle) -> Client {
        let origin = format!("http://127.0.0.1:{}", server.addr().port());
        let socket = connect_with(server, Some(server.token()), Some(&origin)).await.unwrap();
        let mut client = Client { socket, hello: Value::Null };
        match client.next(Duration::from_secs(10)).await {
            Some(Incoming::Text(v)) if v["type"] == "hello" => client.hello = v,
            _ => panic!("no hello"),
        }
        client
    }

    async fn send(&mut self, v: Value) {
        self.socket.send(Message::Text(v.to_string().into())).await.unwrap();
    }

    async fn send_raw(&mut self, text: String) {
        self.socket.send(Message::Text(text.into())).await.unwrap();
    }

    async fn next(&mut self, timeout: Duration) -> Option<Incoming> {
        loop {
            let m = tokio::time::timeout(timeout, self.socket.next()).await.ok()??.expect("a WebSocket message");
            match m {
                Message::Text(t) => return Some(Incoming::Text(serde_json::from_str(&t).unwrap())),
                Message::Binary(b) => {
                    let (header, payload) = encode::open_envelope(&b).expect("a frame envelope");
                    return Some(Incoming::Binary(header, payload.to_vec()));
                }
                _ => continue,
            }
        }
    }

    /// The next text message (frames in between are acknowledged and skipped).
    async fn reply(&mut self) -> Value {
        loop {
            match self.next(Duration::from_secs(20)).await.expect("a reply") {
                Incoming::Text(v) => return v,
                Incoming::Binary(h, _) => self.ack(&h).await,
            }
        }
    }

    /// Acknowledges a binary message, as the page does every one (screenshots included).
    async fn ack(&mut self, header: &Value) {
        assert!(header["seq"].is_u64(), "every binary message has a seq: {header}");
        self.send(json!({"type": "ack", "seq": header["seq"]})).await;
    }

    /// Every frame up to and including the final frame of `state_seq`, acknowledging each.
    async fn frames_until_final(&mut self, state_seq: u64) -> Vec<(Value, Vec<u8>)> {
        let mut frames = Vec::new();
        loop {
            match self.next(Duration::from_secs(60)).await.expect("frames until the final one") {
                Incoming::Text(v) => panic!("unexpected message {v}"),
                Incoming::Binary(h, p) => {
                    self.ack(&h).await;
                    let done = h["final"] == true && h["state_seq"] == state_seq;
                    frames.push((h, p));
                    if done {
                        return frames;
                    }
                }
            }
        }
    }

    /// What arrives within `wait`.
    async fn drain(&mut self, wait: Duration) -> Vec<Incoming> {
        let mut out = Vec::new();
        let end = Instant::now() + wait;
        while let Some(m) = self.next(end.saturating_duration_since(Instant::now())).await {
            out.push(m);
        }
        out
    }
}

fn state_at(width: u32, height: u32) -> ViewState {
    let mut s = ViewState::initial(&tetray::Scene::new(mesh()).unwrap(), ImageSize { width, height }).unwrap();
    s.size = ImageSize { width, height };
    s
}

fn state_message(seq: u64, state: &ViewState, interacting: bool) -> Value {
    json!({"type": "state", "seq": seq, "state": state.to_value(), "interacting": interacting})
}

fn floats(payload: &[u8]) -> Vec<[f32; 4]> {
    encode::decode_rgba32f(payload).expect("rgba32f payload")
}

fn bits(p: &[f32; 4]) -> [u32; 4] {
    p.map(f32::to_bits)
}

// ---------------------------------------------------------------------------------------------------------
// HTTP: the token, Host and Origin checks, the routes.

#[test]
fn requests_without_the_right_token_are_refused() {
    let (server, _) = start();
    assert_eq!(http_get(&server, "/api/meta", &[]).0, 401);
    assert_eq!(http_get(&server, "/", &[]).0, 401);
    assert_eq!(http_get(&server, "/viewer.js", &[]).0, 401);
    assert_eq!(http_get(&server, "/api/meta?token=0123456789abcdef0123456789abcdef", &[]).0, 403);
    let wrong = server.token().replace(|c: char| c != '0', "0");
    assert_eq!(http_get(&server, &format!("/api/meta?token={wrong}"), &[]).0, 403);
    assert_eq!(http_get(&server, "/api/meta", &[("Authorization", "Bearer nope")]).0, 403);
    let bearer = format!("Bearer {}", server.token());
    assert_eq!(http_get(&server, "/api/meta", &[("Authorization", &bearer)]).0, 200);
}

#[test]
fn the_page_sets_an_http_only_strict_cookie_that_then_suffices() {
    let (server, model) = start();
    let (status, head, _) = http_get(&server, &format!("/?token={}", server.token()), &[]);
    assert_eq!(status, 200, "{head}");
    let port = server.addr().port();
    let cookie_line = head.lines().find(|l| l.to_ascii_lowercase().starts_with("set-cookie:")).expect("a cookie");
    assert!(cookie_line.contains(&format!("tetray_token_{port}={}", server.token())), "{cookie_line}");
    assert!(cookie_line.contains("HttpOnly") && cookie_line.contains("SameSite=Strict"), "{cookie_line}");
    let cookie = format!("tetray_token_{port}={}", server.token());
    let (status, head, body) = http_get(&server, "/api/meta", &[("Cookie", &cookie)]);
    assert_eq!(status, 200, "{head}");
    let meta: Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(&meta, model.meta());
    assert_eq!(meta["name"], "test grid");
    assert_eq!(meta["tets"], model.mesh().tets().len());
    assert_eq!(meta["default_field"], "density");
    assert_eq!(meta["fields"][0]["association"], "point");
    // Another port's cookie is not this server's.
    let other = format!("tetray_token_{}={}", port.wrapping_add(1), server.token());
    assert_eq!(http_get(&server, "/api/meta", &[("Cookie", &other)]).0, 401);
}

#[test]
fn foreign_hosts_and_origins_are_refused() {
    let (server, _) = start();
    let port = server.addr().port();
    let meta = format!("/api/meta?token={}", server.token());
    assert_eq!(http_get(&server, &meta, &[("Host", &format!("evil.example:{port}"))]).0, 403);
    assert_eq!(http_get(&server, &meta, &[("Host", "127.0.0.1:1")]).0, 403);
    assert_eq!(http_get(&server, &meta, &[("Host", &format!("localhost:{port}"))]).0, 200);
    assert_eq!(http_get(&server, &meta, &[("Origin", "http://evil.example")]).0, 403);
    assert_eq!(http_get(&server, &meta, &[("Origin", &format!("https://127.0.0.1:{port}"))]).0, 403);
    assert_eq!(http_get(&server, &meta, &[("Origin", &format!("http://localhost:{port}"))]).0, 200);
}

#[test]
fn allowed_host_names_are_accepted_and_no_others() {
    let config = ServerConfig { allowed_hosts: vec!["viewer.example".into()], ..ServerConfig::default() };
    let server = Server::bind(model(), config).unwrap().spawn();
    let port = server.addr().port();
    let meta = format!("/api/meta?token={}", server.token());
    assert_eq!(http_get(&server, &meta, &[("Host", &format!("viewer.example:{port}"))]).0, 200);
    assert_eq!(http_get(&server, &meta, &[("Host", &format!("VIEWER.example:{port}"))]).0, 200);
    assert_eq!(http_get(&server, &meta, &[("Host", &format!("other.example:{port}"))]).0, 403);
    assert_eq!(http_get(&server, &meta, &[("Host", "viewer.example:1")]).0, 403);
    let origin = format!("http://viewer.example:{port}");
    assert_eq!(http_get(&server, &meta, &[("Host", &format!("viewer.example:{port}")), ("Origin", &origin)]).0, 200);
}

#[test]
fn cookie_requests_from_other_sites_are_refused_and_every_response_is_same_origin_only() {
    let (server, _) = start();
    let cookie = format!("tetray_token_{}={}", server.addr().port(), server.token());
    let with_site = |site: &str| http_get(&server, "/api/meta", &[("Cookie", &cookie), ("Sec-Fetch-Site", site)]);
    assert_eq!(with_site("same-site").0, 403);
    assert_eq!(with_site("cross-site").0, 403);
    assert_eq!(with_site("same-origin").0, 200);
    assert_eq!(with_site("none").0, 200);
    assert_eq!(http_get(&server, "/api/meta", &[("Cookie", &cookie)]).0, 200);
    // A token in the URL is the requester's own (the browser is opened on a `file:` redirect page).
    let page = format!("/?token={}", server.token());
    assert_eq!(http_get(&server, &page, &[("Sec-Fetch-Site", "cross-site")]).0, 200);
    let has = |head: &str, line: &str| head.to_ascii_lowercase().lines().any(|l| l.trim() == line);
    for (status, head) in [
        (403, with_site("same-site").1),
        (401, http_get(&server, "/api/meta", &[]).1),
        (200, with_site("same-origin").1),
    ] {
        assert!(head.starts_with(&format!("HTTP/1.1 {status}")), "{head}");
        assert!(has(&head, "cross-origin-resource-policy: same-origin"), "{head}");
        assert!(has(&head, "x-content-type-options: nosniff"), "{head}");
    }
    let (status, head, _) = http_get(&server, &page, &[]);
    assert_eq!(status, 200);
    let csp = "content-security-policy: default-src 'self'; img-src 'self' blob: data:; style-src 'self' \
               'unsafe-inline'; connect-src 'self' ws: wss:";
    assert!(has(&head, csp), "{head}");
}

#[test]
fn assets_are_served_with_their_types_and_unknown_files_are_404() {
    let (server, _) = start();
    let t = server.token();
    for asset in tetray_view::assets::all() {
        let (status, head, body) = http_get(&server, &format!("/{}?token={t}", asset.name), &[]);
        assert_eq!(status, 200, "{}: {head}", asset.name);
        assert!(head.contains(asset.content_type), "{}: {head}", asset.name);
        assert_eq!(body, asset.bytes);
    }
    assert!(tetray_view::assets::get("index.html").is_some(), "the page is embedded");
    assert_eq!(http_get(&server, &format!("/nothing.js?token={t}"), &[]).0, 404);
    assert_eq!(http_get(&server, &format!("/..%2fCargo.toml?token={t}"), &[]).0, 404);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn websocket_upgrades_need_the_token_and_a_local_origin() {
    let (server, _) = start();
    let port = server.addr().port();
    let local = format!("http://127.0.0.1:{port}");
    let status = |r: Result<Socket, tokio_tungstenite::tungstenite::Error>| match r {
        Err(tokio_tungstenite::tungstenite::Error::Http(response)) => response.status().as_u16(),
        Err(e) => panic!("{e}"),
        Ok(_) => 101,
    };
    assert_eq!(status(connect_with(&server, None, Some(&local)).await), 401);
    assert_eq!(status(connect_with(&server, Some("0123456789abcdef0123"), Some(&local)).await), 403);
    assert_eq!(status(connect_with(&server, Some(server.token()), Some("http://evil.example")).await), 403);
    assert_eq!(status(connect_with(&server, Some(server.token()), Some(&local)).await), 101);
    // Without an Origin (not a browser), the token suffices.
    assert_eq!(status(connect_with(&server, Some(server.token()), None).await), 101);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sessions_are_capped_and_a_closed_one_frees_its_slot() {
    let config = ServerConfig { max_sessions: 2, ..ServerConfig::default() };
    let server = Server::bind(model(), config).unwrap().spawn();
    let origin = format!("http://127.0.0.1:{}", server.addr().port());
    let mut first = Client::connect(&server).await;
    let _second = Client::connect(&server).await;
    match connect_with(&server, Some(server.token()), Some(&origin)).await {
        Err(tokio_tungstenite::tungstenite::Error::Http(response)) => {
            assert_eq!(response.status().as_u16(), 503);
            let body = String::from_utf8_lossy(response.body().as_deref().unwrap_or_default()).to_string();
            assert!(body.contains("too many"), "{body}");
        }
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("a third session was let in"),
    }
    first.socket.close(None).await.unwrap();
    drop(first);
    let end = Instant::now() + Duration::from_secs(20);
    loop {
        match connect_with(&server, Some(server.token()), Some(&origin)).await {
            Ok(_) => break,
            Err(tokio_tungstenite::tungstenite::Error::Http(r)) if r.status() == 503 && Instant::now() < end => {
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
            Err(e) => panic!("the closed session's slot was not freed: {e}"),
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn each_connection_is_its_own_session_and_the_api_reads_it() {
    let (server, model) = start();
    let mut a = Client::connect(&server).await;
    let b = Client::connect(&server).await;
    let (ida, idb) = (a.hello["session"].as_str().unwrap().to_string(), b.hello["session"].as_str().unwrap());
    assert_ne!(ida, idb);
    assert_eq!(a.hello["meta"], *model.meta());
    assert_eq!(ViewState::from_value(&a.hello["state"]).unwrap(), *model.initial_state());
    assert!(a.hello["limits"]["max_message_bytes"].as_u64().unwrap() >= 1 << 20);
    let mut s = state_at(40, 30);
    s.ui = json!({"panel": "open"});
    a.send(state_message(1, &s, false)).await;
    a.frames_until_final(1).await;
    let t = server.token();
    let (status, _, body) = http_get(&server, &format!("/api/state?session={ida}&token={t}"), &[]);
    assert_eq!(status, 200);
    assert_eq!(ViewState::from_value(&serde_json::from_slice(&body).unwrap()).unwrap(), s);
    let (_, _, body) = http_get(&server, &format!("/api/state?session={idb}&token={t}"), &[]);
    assert_eq!(ViewState::from_value(&serde_json::from_slice(&body).unwrap()).unwrap(), *model.initial_state());
    assert_eq!(http_get(&server, &format!("/api/state?session=nope&token={t}"), &[]).0, 404);
    let (status, head, png) =
        http_get(&server, &format!("/api/screenshot?session={ida}&width=50&height=20&token={t}"), &[]);
    assert_eq!(status, 200, "{head}");
    assert_eq!(&png[1..4], b"PNG");
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 50);
    let (status, _, body) =
        http_get(&server, &format!("/api/screenshot?session={ida}&width=0&height=20&token={t}"), &[]);
    assert_eq!(status, 400, "{}", String::from_utf8_lossy(&body));
}

// ---------------------------------------------------------------------------------------------------------
// The scheduler, through the WebSocket.

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_final_frame_is_the_engines_image_bit_for_bit() {
    let (server, _) = start();
    let mut c = Client::connect(&server).await;
    c.send(json!({"type": "options", "final_format": "rgba32f"})).await;
    let mut state = state_at(90, 70);
    state.transfer.log = false;
    state.options.early_termination = Some(0.98);
    c.send(state_message(5, &state, false)).await;
    let frames = c.frames_until_final(5).await;
    let (h, payload) = frames.last().unwrap();
    assert_eq!(
        (h["format"].as_str(), h["quality"].as_str(), &h["stride"]),
        (Some("rgba32f"), Some("exact"), &json!(1))
    );
    assert_eq!((h["width"].as_u64(), h["height"].as_u64()), (Some(90), Some(70)));
    assert!(h["stats"]["active_pixels"].as_u64().unwrap() > 0 && h["stats"]["failed_rays"] == 0);
    assert!(h["seq"].as_u64().is_some() && h["latency_ms"].as_f64().is_some() && h["render_ms"].as_f64().is_some());
    // The same state rendered by the engine alone, on a scene built as `tetray render` builds it.
    let (scene, _) = tetray::Scene::new_reordered(mesh()).unwrap();
    let resolved = state.resolve(&scene.mesh).unwrap();
    let expected = scene.render(&resolved.settings, Default::default()).unwrap().image;
    let got = floats(payload);
    assert_eq!(got.len(), expected.pixels.len());
    let differing = got.iter().zip(&expected.pixels).filter(|(a, b)| bits(a) != bits(b)).count();
    assert_eq!(differing, 0, "pixels differing from the engine's image");
    assert!(got.iter().any(|p| p[3] > 0.0));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn refining_frames_are_the_final_pixels_at_their_stride() {
    let (server, _) = start();
    let mut c = Client::connect(&server).await;
    c.send(json!({"type": "options", "final_format": "rgba32f", "progress_format": "rgba32f"})).await;
    let (w, h) = (403u32, 301u32);
    c.send(state_message(1, &state_at(w, h), false)).await;
    let frames = c.frames_until_final(1).await;
    let (fh, fp) = frames.last().unwrap();
    assert_eq!(fh["final"], true);
    let full = floats(fp);
    let refining: Vec<_> = frames.iter().filter(|(h, _)| h["quality"] == "refining").collect();
    assert!(!refining.is_empty(), "no refining frame");
    let mut last_stride = 16;
    for (rh, rp) in refining {
        assert_eq!(rh["final"], false);
        let s = rh["stride"].as_u64().unwrap() as u32;
        assert!([8, 4, 2].contains(&s) && s < last_stride, "strides go 8, 4, 2: {rh}");
        last_stride = s;
        let (rw, rhh) = (rh["width"].as_u64().unwrap() as u32, rh["height"].as_u64().unwrap() as u32);
        assert_eq!((rw, rhh), (w.div_ceil(s), h.div_ceil(s)));
        let sub = floats(rp);
        for y in 0..rhh {
            for x in 0..rw {
                let a = sub[(y * rw + x) as usize];
                let b = full[(y * s * w + x * s) as usize];
                assert_eq!(bits(&a), bits(&b), "stride {s} pixel ({x}, {y})");
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_new_state_cancels_the_frame_in_flight() {
    let (server, _) = start();
    let mut c = Client::connect(&server).await;
    // Large enough that it usually is still rendering when the next state comes. Whether it is or not,
    // the first frame is acknowledged only after the next state is sent: until then at most two frames
    // of state 1 go out (its first two refining frames), and the rest, its final frame included, has
    // been superseded by the time there is room. (Acknowledging first made this a race, which a quick
    // machine lost: the final frame finished and went out before state 2 came.)
    c.send(state_message(1, &state_at(1600, 1600), false)).await;
    let first = match c.next(Duration::from_secs(30)).await.expect("a first frame") {
        Incoming::Binary(h, _) => h,
        Incoming::Text(v) => panic!("{v}"),
    };
    assert_eq!((first["state_seq"].as_u64(), first["quality"].as_str()), (Some(1), Some("refining")));
    let sent = Instant::now();
    c.send(state_message(2, &state_at(64, 48), false)).await;
    c.ack(&first).await;
    let frames = c.frames_until_final(2).await;
    let elapsed = sent.elapsed();
    assert!(frames.iter().all(|(h, _)| !(h["final"] == true && h["state_seq"] == 1)), "the cancelled final arrived");
    // Nothing more of state 1 comes later either.
    for m in c.drain(Duration::from_millis(500)).await {
        if let Incoming::Binary(h, _) = m {
            assert_ne!(h["state_seq"], 1, "a frame of the cancelled state: {h}");
        }
    }
    assert!(elapsed < Duration::from_secs(5), "the small state waited {elapsed:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn at_most_two_frames_wait_for_an_ack_and_the_held_one_is_the_newest() {
    let (server, _) = start();
    let mut c = Client::connect(&server).await;
    c.send(state_message(1, &state_at(320, 240), false)).await;
    // No acks: two frames come, then nothing while the rest of the frames are made.
    let mut got = Vec::new();
    for m in c.drain(Duration::from_millis(1500)).await {
        match m {
            Incoming::Binary(h, _) => got.push(h),
            Incoming::Text(v) => panic!("{v}"),
        }
    }
    assert_eq!(got.len(), 2, "frames sent without an ack: {got:?}");
    assert!(got.iter().all(|h| h["final"] == false));
    assert_eq!(got[1]["seq"].as_u64().unwrap(), got[0]["seq"].as_u64().unwrap() + 1);
    // Acknowledging the second (cumulative) releases the held frame: the final one, not a stale refining frame.
    c.send(json!({"type": "ack", "seq": got[1]["seq"]})).await;
    let held = match c.next(Duration::from_secs(10)).await.expect("the held frame") {
        Incoming::Binary(h, _) => h,
        Incoming::Text(v) => panic!("{v}"),
    };
    assert_eq!((held["final"].as_bool(), held["state_seq"].as_u64()), (Some(true), Some(1)), "{held}");
    assert_eq!(held["seq"].as_u64().unwrap(), got[1]["seq"].as_u64().unwrap() + 1);
    assert!(c.drain(Duration::from_millis(300)).await.is_empty());
    // An ack of a frame never sent is an error.
    c.send(json!({"type": "ack", "seq": 999})).await;
    let e = c.reply().await;
    assert_eq!(e["type"], "error");
    assert!(e["message"].as_str().unwrap().contains("999"), "{e}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn interacting_states_get_one_smaller_coarse_frame_never_final() {
    let (server, _) = start();
    let mut c = Client::connect(&server).await;
    let (w, h) = (256u32, 192u32);
    let mut coarse = Vec::new();
    for seq in 1..=3 {
        let mut s = state_at(w, h);
        s.camera.position[0] += seq as f64 * 0.01;
        c.send(state_message(seq, &s, true)).await;
        for m in c.drain(Duration::from_millis(400)).await {
            match m {
                Incoming::Binary(h, p) => {
                    c.ack(&h).await;
                    coarse.push((h, p));
                }
                Incoming::Text(v) => panic!("{v}"),
            }
        }
    }
    assert_eq!(coarse.len(), 3, "one coarse frame per interacting state");
    for (i, (hd, payload)) in coarse.iter().enumerate() {
        assert_eq!(hd["state_seq"], i as u64 + 1);
        assert_eq!((hd["quality"].as_str(), hd["final"].as_bool()), (Some("coarse"), Some(false)), "{hd}");
        let s = hd["stride"].as_u64().unwrap() as u32;
        assert!([4, 8, 16].contains(&s), "{hd}");
        assert_eq!(
            (hd["width"].as_u64(), hd["height"].as_u64()),
            (Some(w.div_ceil(s) as u64), Some(h.div_ceil(s) as u64))
        );
        assert_eq!((hd["image_width"].as_u64(), hd["image_height"].as_u64()), (Some(w as u64), Some(h as u64)));
        assert_eq!(hd["format"], "jpeg");
        assert_eq!(&payload[..2], &[0xff, 0xd8]);
    }
    // Letting go renders the still view to its final frame.
    c.send(state_message(4, &state_at(w, h), false)).await;
    let frames = c.frames_until_final(4).await;
    let (fh, fp) = frames.last().unwrap();
    assert_eq!((fh["width"].as_u64(), fh["format"].as_str()), (Some(w as u64), Some("png")));
    assert_eq!(&fp[1..4], b"PNG");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_messages_get_errors_and_the_connection_survives() {
    let (server, _) = start();
    let mut c = Client::connect(&server).await;
    let good = state_at(32, 24).to_value();
    let mut bad_camera = good.clone();
    bad_camera["camera"]["position"][2] = json!("x");
    let mut unknown_key = good.clone();
    unknown_key["colour"] = json!(1);
    let cases: Vec<(String, &str)> = vec![
        ("{".into(), "malformed JSON"),
        ("[1, 2]".into(), "JSON object"),
        (json!({"id": 1}).to_string(), "no 'type'"),
        (json!({"type": 7}).to_string(), "'type' must be a string"),
        (json!({"type": "fly"}).to_string(), "unknown message type 'fly'"),
        (json!({"type": "state", "state": good}).to_string(), "'seq' is missing"),
        (json!({"type": "state", "seq": "one", "state": good}).to_string(), "'seq' must be a non-negative integer"),
        (json!({"type": "state", "seq": 1}).to_string(), "'state' is missing"),
        (json!({"type": "state", "seq": 2, "state": bad_camera}).to_string(), "camera.position[2]"),
        (json!({"type": "state", "seq": 3, "state": unknown_key}).to_string(), "colour"),
        (json!({"type": "state", "seq": 4, "state": good, "interacting": "yes"}).to_string(), "'interacting'"),
        (json!({"type": "ack"}).to_string(), "'seq' is missing"),
        (json!({"type": "options", "final_format": "tiff"}).to_string(), "final_format"),
        (json!({"type": "histogram", "id": 1, "bins": 0}).to_string(), "'bins'"),
        (json!({"type": "histogram", "id": 2, "field": "nope"}).to_string(), "nope"),
        (json!({"type": "histogram", "id": 3, "range": [2, 1]}).to_string(), "'range'"),
        (json!({"type": "histogram", "id": 4, "bogus": 1}).to_string(), "unknown key 'bogus'"),
        (json!({"type": "tf_auto", "id": 5, "depth": -1}).to_string(), "'depth'"),
        (json!({"type": "parse_tf", "id": 6, "text": "not a transfer function"}).to_string(), "parse_tf"),
        (json!({"type": "colormap", "id": 7, "name": "rainbow"}).to_string(), "rainbow"),
        (json!({"type": "camera", "id": 8, "preset": "+w"}).to_string(), "+w"),
        (json!({"type": "screenshot", "id": 9, "width": 0, "height": 10}).to_string(), "'width'"),
        (json!({"type": "screenshot", "id": 10, "width": 16384, "height": 16384}).to_string(), "pixels"),
        (format!("{{\"type\": \"get_state\", \"id\": 11, \"pad\": \"{}\"}}", "x".repeat(1_200_000)), "over the limit"),
    ];
    for (text, expected) in &cases {
        c.send_raw(text.clone()).await;
        let reply = c.reply().await;
        assert_eq!(reply["type"], "error", "{text:.80} -> {reply}");
        let message = reply["message"].as_str().unwrap();
        assert!(message.contains(expected), "{text:.80}: expected '{expected}' in '{message}'");
        // (An oversized message is not parsed, so its error answers no id.)
        if let Some(v) = serde_json::from_str::<Value>(text).ok().filter(|_| text.len() < 1 << 20) {
            for key in ["id", "seq"] {
                if v.get(key).is_some() {
                    assert_eq!(reply[key], v[key], "the error answers the {key}: {reply}");
                }
            }
        }
    }
    // Still up, and a state after the refused ones renders; a seq not after the last is refused.
    c.send(json!({"type": "state", "seq": 20, "state": good})).await;
    c.frames_until_final(20).await;
    c.send(json!({"type": "state", "seq": 20, "state": good})).await;
    assert!(c.reply().await["message"].as_str().unwrap().contains("not after"));
    c.send(json!({"type": "get_state", "id": "g"})).await;
    let r = c.reply().await;
    assert_eq!((r["type"].as_str(), r["id"].as_str()), (Some("state"), Some("g")));
    assert_eq!(ViewState::from_value(&r["state"]).unwrap(), state_at(32, 24));
    // Binary messages are not part of the protocol.
    c.socket.send(Message::Binary(vec![1, 2, 3].into())).await.unwrap();
    assert!(c.reply().await["message"].as_str().unwrap().contains("binary"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn requests_get_their_answers() {
    let (server, model) = start();
    let mut c = Client::connect(&server).await;
    c.send(json!({"type": "histogram", "id": 1, "bins": 32})).await;
    let h = c.reply().await;
    assert_eq!(
        (h["type"].as_str(), h["id"].as_u64(), h["field"].as_str()),
        (Some("histogram"), Some(1), Some("density"))
    );
    let counts: Vec<f64> = h["counts"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(counts.len(), 32);
    let mesh = model.mesh();
    let volume: f64 = (0..mesh.tets().len()).map(|c| mesh.signed_volume6(c).abs() / 6.0).sum();
    let total: f64 = counts.iter().sum::<f64>() + h["below"].as_f64().unwrap() + h["above"].as_f64().unwrap();
    assert!((total - volume).abs() < 1e-6 * volume, "volume-weighted: {total} vs {volume}");

    c.send(json!({"type": "tf_auto", "id": 2, "colormap": "magma", "depth": 2})).await;
    let t = c.reply().await;
    assert_eq!((t["type"].as_str(), t["id"].as_u64()), (Some("transfer"), Some(2)));
    tetray::presets::tetray_from_value(&t["transfer"]).expect("tetray transfer-function JSON");

    let paraview = r#"[{"Name": "A", "RGBPoints": [0, 0, 0, 1, 1, 1, 0, 0]}, {"Name": "B", "RGBPoints": [0, 1, 1, 1, 1, 0, 0, 0]}]"#;
    c.send(json!({"type": "parse_tf", "id": 3, "text": paraview, "preset": "B"})).await;
    let t = c.reply().await;
    assert_eq!(t["presets"], json!(["A", "B"]));
    let file = tetray::presets::tetray_from_value(&t["transfer"]).unwrap();
    assert!(file.description.unwrap().contains("'B'"));

    c.send(json!({"type": "colormap", "id": 4, "name": "inferno"})).await;
    let t = c.reply().await;
    let file = tetray::presets::tetray_from_value(&t["transfer"]).unwrap();
    assert_eq!(file.transfer.opacity_nodes(), &tetray::presets::default_opacity()[..]);

    c.send(json!({"type": "camera", "id": 5, "preset": "+x", "orthographic": true})).await;
    let cam = c.reply().await;
    assert_eq!(cam["camera"]["projection"], "orthographic");
    let p = &cam["camera"]["position"];
    let f = &cam["camera"]["focal_point"];
    assert!(f[0].as_f64().unwrap() > p[0].as_f64().unwrap(), "+x looks along +X: {cam}");
    assert_eq!(cam["camera"]["view_up"], json!([0.0, 0.0, 1.0]));
    c.send(json!({"type": "camera", "id": 6, "preset": "reset"})).await;
    let mut s = model.initial_state().clone();
    let cam = c.reply().await;
    assert_eq!(cam["camera"], s.to_value()["camera"]);

    s.colorbar = true;
    c.send(json!({"type": "screenshot", "id": 7, "width": 120, "height": 80, "state": s.to_value()})).await;
    let (header, png) = loop {
        match c.next(Duration::from_secs(20)).await.expect("a screenshot") {
            Incoming::Binary(h, p) if h["kind"] == "screenshot" => break (h, p),
            Incoming::Binary(h, _) => c.ack(&h).await,
            Incoming::Text(v) => panic!("{v}"),
        }
    };
    assert_eq!(
        (header["id"].as_u64(), header["format"].as_str(), header["width"].as_u64()),
        (Some(7), Some("png"), Some(120))
    );
    // The same as the engine renders and annotates it (as `tetray render --state` would write it).
    let mut expected_state = s.clone();
    expected_state.size = ImageSize { width: 120, height: 80 };
    let resolved = expected_state.resolve(model.mesh()).unwrap();
    let image = model.scene().render(&resolved.settings, Default::default()).unwrap().image;
    let rgba = expected_state.rgba8(&image, &resolved, &model.mesh().bounds());
    assert_eq!(png, encode::png(&rgba, 120, 80).unwrap());
    // Screenshots are acknowledged like frames; a notebook view's `connect` gets the hello again.
    c.ack(&header).await;
    c.send(json!({"type": "connect"})).await;
    let hello = c.reply().await;
    assert_eq!((hello["type"].as_str(), &hello["session"]), (Some("hello"), &c.hello["session"]));
}

/// The widget bundle as the page's reference bundler (`web/tools/bundle.mjs`) makes it, byte for byte,
/// when node is installed.
#[test]
fn the_widget_bundle_matches_the_reference_bundler() {
    let ours = tetray_view::assets::widget_bundle().expect("the page's modules join");
    assert!(ours.starts_with(tetray_view::assets::BUNDLE_HEADER));
    assert!(ours.contains("export function createViewer"));
    let web = concat!(env!("CARGO_MANIFEST_DIR"), "/web");
    match std::process::Command::new("node").arg(format!("{web}/tools/bundle.mjs")).output() {
        Ok(out) if out.status.success() => {
            assert!(ours == String::from_utf8(out.stdout).unwrap(), "the bundle differs from bundle.mjs's");
        }
        Ok(out) => panic!("bundle.mjs failed: {}", String::from_utf8_lossy(&out.stderr)),
        Err(_) => eprintln!("skipped the comparison with web/tools/bundle.mjs: node is not installed"),
    }
}
