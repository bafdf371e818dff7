//! The HTTP and WebSocket server of `tetray view` (feature `server`): a thin shell that serves the
//! embedded page, checks every request, and pumps each WebSocket into a [`Session`].
//!
//! Checks, in this order, on every request including the WebSocket upgrade:
//! 1. `Host` must name the bound address (`127.0.0.1:PORT`, `localhost:PORT`, `[::1]:PORT`, the `--host`
//!    name with the port, or one of [`ServerConfig::allowed_hosts`]), else 403: a DNS-rebinding page
//!    reaches the port under its own name.
//! 2. A present `Origin` must be `http://` + such a host, else 403: a foreign page cannot drive the
//!    viewer (cross-site WebSocket hijacking). A missing `Origin` is accepted: browsers always send it
//!    on WebSocket upgrades and cross-origin requests, so only non-browser clients omit it, and those
//!    must hold the token.
//! 3. The token: `?token=T`, the cookie `tetray_token_PORT`, or `Authorization: Bearer T`, compared in
//!    constant time; missing 401, wrong 403. `GET /` sets the cookie (HttpOnly, SameSite=Strict), so the
//!    page's modules and its WebSocket need no token in their URLs. The cookie name carries the port
//!    because cookies are per host, not per port: two viewers open at once keep their own.
//! 4. A request holding only the cookie whose `Sec-Fetch-Site` is `cross-site` or `same-site` gets 403:
//!    browsers send no `Origin` on `<img>`/`<script>` loads, and a page on another port of `localhost`
//!    is same-site, so the Strict cookie goes along. `same-origin` (the page) and `none` (a typed
//!    address) pass, and so does a token in the URL or header, which the requester knows.
//!
//! Every response, refusals included, carries `Cross-Origin-Resource-Policy: same-origin`,
//! `X-Content-Type-Options: nosniff`, `Cache-Control: no-store`, `X-Frame-Options: DENY` and
//! `Referrer-Policy: no-referrer`; the page also a Content-Security-Policy ([`PAGE_CSP`]).

use crate::assets;
use crate::model::Model;
use crate::protocol::{random_hex, screenshot_png, Limits, Outgoing, Session};
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Query, Request, State};
use axum::http::{header, HeaderMap, HeaderName, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use std::collections::HashMap;
use std::net::{IpAddr, SocketAddr, ToSocketAddrs};
use std::sync::{Arc, Mutex, Weak};
use std::time::Duration;

/// WebSocket sessions at once, by default ([`ServerConfig::max_sessions`]); further upgrades get 503.
pub const MAX_SESSIONS: usize = 32;

/// Incoming messages a session may have waiting; the socket is not read meanwhile (TCP pushes back), so
/// a flood of large messages holds at most this many (each up to twice `max_message_bytes`).
const INCOMING_QUEUE: usize = 16;

/// How to serve.
#[derive(Clone, Debug)]
pub struct ServerConfig {
    /// The address to bind (default `127.0.0.1`); anything but a loopback address gets a warning on
    /// stderr, since the token is then all that protects the viewer.
    pub host: String,
    /// 0 takes any free port.
    pub port: u16,
    /// The access token; `None` draws 32 random hex digits.
    pub token: Option<String>,
    /// Open the page in a browser (`xdg-open` or `open`, when one is installed; never an error).
    pub open_browser: bool,
    /// Further `Host` names accepted (with or without `:PORT`; `tetray view --allow-host NAME`), e.g. the
    /// name other machines reach this one by. Bound to an unspecified address (`0.0.0.0`, `::`), the
    /// machine's own host name (`/etc/hostname`, else `$HOSTNAME`) is accepted too.
    pub allowed_hosts: Vec<String>,
    /// WebSocket sessions at once ([`MAX_SESSIONS`] by default); a closed one frees its slot.
    pub max_sessions: usize,
    pub limits: Limits,
}

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            host: "127.0.0.1".into(),
            port: 0,
            token: None,
            open_browser: false,
            allowed_hosts: Vec::new(),
            max_sessions: MAX_SESSIONS,
            limits: Limits::default(),
        }
    }
}

/// Why the server could not start or stopped.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("cannot resolve host '{host}': {source}")]
    Resolve {
        host: String,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        addr: String,
        #[source]
        source: std::io::Error,
    },
    #[error("the token must be 16 to 256 characters of [A-Za-z0-9_-]")]
    BadToken,
    #[error("server: {0}")]
    Io(#[from] std::io::Error),
}

struct App {
    model: Arc<Model>,
    token: String,
    cookie: String,
    hosts: Vec<String>,
    limits: Limits,
    sessions: Mutex<HashMap<String, Weak<Session>>>,
    /// One HTTP screenshot at a time: each may take up to `limits.max_render_bytes`.
    screenshots: tokio::sync::Semaphore,
    /// One permit per WebSocket session, held until its worker has dropped it.
    session_slots: Arc<tokio::sync::Semaphore>,
}

/// A bound, not yet running server: the address and token are known, so a caller can print the URL or a
/// test can connect once it runs.
pub struct Server {
    app: Arc<App>,
    listener: std::net::TcpListener,
    addr: SocketAddr,
    open_browser: bool,
    /// The machine's host name, when bound to an unspecified address and the name is known.
    hostname: Option<String>,
}

/// A server running on its own thread ([`Server::spawn`]); dropping it stops it.
pub struct ServerHandle {
    addr: SocketAddr,
    token: String,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<Result<(), ServeError>>>,
}

fn host_with_port(ip: IpAddr, port: u16) -> String {
    match ip {
        IpAddr::V4(v4) => format!("{v4}:{port}"),
        IpAddr::V6(v6) => format!("[{v6}]:{port}"),
    }
}

impl Server {
    /// Binds the listening socket.
    pub fn bind(model: Arc<Model>, config: ServerConfig) -> Result<Server, ServeError> {
        let token = match config.token {
            Some(t) => {
                let ok = (16..=256).contains(&t.len())
                    && t.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
                if !ok {
                    return Err(ServeError::BadToken);
                }
                t
            }
            None => random_hex(16),
        };
        let candidates: Vec<SocketAddr> = (config.host.as_str(), config.port)
            .to_socket_addrs()
            .map_err(|source| ServeError::Resolve { host: config.host.clone(), source })?
            .collect();
        let listener = std::net::TcpListener::bind(&candidates[..])
            .map_err(|source| ServeError::Bind { addr: format!("{}:{}", config.host, config.port), source })?;
        let addr = listener.local_addr()?;
        if !addr.ip().is_loopback() {
            eprintln!(
                "tetray view: warning: listening on {addr}, not a loopback address: anyone who can reach it and \
                 has the token can use the viewer"
            );
        }
        let port = addr.port();
        let mut hosts = vec![
            format!("127.0.0.1:{port}"),
            format!("localhost:{port}"),
            format!("[::1]:{port}"),
            host_with_port(addr.ip(), port),
        ];
        let configured = if config.host.contains(':') && !config.host.starts_with('[') {
            format!("[{}]:{port}", config.host)
        } else {
            format!("{}:{port}", config.host)
        };
        hosts.push(configured);
        // Bound to every interface, other machines reach the viewer by this machine's name.
        let hostname = if addr.ip().is_unspecified() { machine_hostname() } else { None };
        if let Some(name) = &hostname {
            hosts.push(format!("{name}:{port}"));
        }
        for h in &config.allowed_hosts {
            hosts.push(if h.rsplit_once(':').is_some_and(|(_, p)| p.parse::<u16>().is_ok()) && !h.ends_with(']') {
                h.clone()
            } else {
                format!("{h}:{port}")
            });
        }
        for h in &mut hosts {
            h.make_ascii_lowercase();
        }
        hosts.sort();
        hosts.dedup();
        let app = Arc::new(App {
            model,
            cookie: format!("tetray_token_{port}"),
            token,
            hosts,
            limits: config.limits,
            sessions: Mutex::new(HashMap::new()),
            screenshots: tokio::sync::Semaphore::new(1),
            session_slots: Arc::new(tokio::sync::Semaphore::new(config.max_sessions)),
        });
        Ok(Server { app, listener, addr, open_browser: config.open_browser, hostname })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn token(&self) -> &str {
        &self.app.token
    }

    /// The page's address with the token: what to open.
    pub fn url(&self) -> String {
        let ip = match self.addr.ip() {
            ip if ip.is_unspecified() && ip.is_ipv4() => IpAddr::from([127, 0, 0, 1]),
            ip if ip.is_unspecified() => IpAddr::from(std::net::Ipv6Addr::LOCALHOST),
            ip => ip,
        };
        format!("http://{}/?token={}", host_with_port(ip, self.addr.port()), self.app.token)
    }

    /// The page's address by the machine's host name, when bound to an unspecified address (`0.0.0.0`,
    /// `::`) and that name is known: what another machine opens.
    pub fn hostname_url(&self) -> Option<String> {
        let name = self.hostname.as_ref()?;
        Some(format!("http://{name}:{}/?token={}", self.addr.port(), self.app.token))
    }

    /// Serves on this thread until the process ends (a runtime of its own).
    pub fn run(self) -> Result<(), ServeError> {
        self.run_until(std::future::pending())
    }

    fn run_until(self, stop: impl std::future::Future<Output = ()> + Send + 'static) -> Result<(), ServeError> {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("tetray-view http")
            .enable_all()
            .build()?;
        if self.open_browser {
            open_browser(&self.url());
        }
        let Server { app, listener, .. } = self;
        let result = runtime.block_on(async move {
            listener.set_nonblocking(true)?;
            let listener = tokio::net::TcpListener::from_std(listener)?;
            axum::serve(listener, router(app)).with_graceful_shutdown(stop).await
        });
        // Open WebSockets are not waited for: their tasks end with the runtime, and their sessions with them.
        runtime.shutdown_timeout(Duration::from_secs(1));
        Ok(result?)
    }

    /// Serves on a new thread; the handle stops it ([`ServerHandle::stop`], or on drop).
    pub fn spawn(self) -> ServerHandle {
        let (addr, token) = (self.addr, self.app.token.clone());
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let thread = std::thread::Builder::new()
            .name("tetray-view server".into())
            .spawn(move || {
                self.run_until(async move {
                    let _ = stopped.await;
                })
            })
            .expect("spawning the server thread");
        ServerHandle { addr, token, stop: Some(stop), thread: Some(thread) }
    }
}

impl ServerHandle {
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn token(&self) -> &str {
        &self.token
    }

    /// Stops the server and waits for it.
    pub fn stop(mut self) -> Result<(), ServeError> {
        self.stop_now()
    }

    fn stop_now(&mut self) -> Result<(), ServeError> {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(ServeError::Io(std::io::Error::other("the server thread panicked"))),
            None => Ok(()),
        }
    }
}

impl Drop for ServerHandle {
    fn drop(&mut self) {
        let _ = self.stop_now();
    }
}

/// `tetray view`: binds, prints `tetray view: URL` on stdout (and a second line with the machine's host
/// name when bound to an unspecified address), opens a browser if asked, and serves until the process
/// ends.
pub fn serve(model: Arc<Model>, config: ServerConfig) -> Result<(), ServeError> {
    let server = Server::bind(model, config)?;
    println!("tetray view: {}", server.url());
    if let Some(url) = server.hostname_url() {
        println!("tetray view: {url}");
    }
    server.run()
}

/// This machine's host name: `/etc/hostname`, else `$HOSTNAME`; `None` when neither holds a plausible
/// name (letters, digits, `-`, `.`, at most 253 characters).
fn machine_hostname() -> Option<String> {
    let file = std::fs::read_to_string("/etc/hostname").ok();
    hostname_from(file.as_deref(), std::env::var("HOSTNAME").ok().as_deref())
}

fn hostname_from(file: Option<&str>, env: Option<&str>) -> Option<String> {
    let plausible = |name: &&str| {
        !name.is_empty()
            && name.len() <= 253
            && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'.')
            && !name.starts_with(['-', '.'])
    };
    let first_line = |text: &str| text.lines().next().unwrap_or("").trim().to_string();
    [file.map(first_line), env.map(|e| e.trim().to_string())]
        .into_iter()
        .flatten()
        .find(|name| plausible(&name.as_str()))
        .map(|name| name.to_ascii_lowercase())
}

/// Starts `xdg-open` or `open` on a redirect file to `url` when one is on the PATH; says so on stderr
/// when neither is. The token never appears in a process's arguments (where any user of the machine can
/// read it): the browser gets the path of a file only this user can read, which redirects to `url`
/// (what Jupyter does). The file and its directory are removed 10 s later.
fn open_browser(url: &str) {
    let path = std::env::var_os("PATH").unwrap_or_default();
    let found =
        ["xdg-open", "open"].into_iter().find(|name| std::env::split_paths(&path).any(|dir| dir.join(name).is_file()));
    let Some(program) = found else {
        eprintln!("tetray view: no xdg-open or open to start a browser; open the address above");
        return;
    };
    let (dir, file) = match write_redirect_file(url) {
        Ok(paths) => paths,
        Err(e) => {
            eprintln!("tetray view: cannot write the page that opens the viewer: {e}; open the address above");
            return;
        }
    };
    let child = std::process::Command::new(program)
        .arg(&file)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn();
    let started = std::time::Instant::now();
    match child {
        // Reaped on a thread of its own, so it never lingers as a zombie; the browser has read the file
        // 10 s after it was started (xdg-open and open return before it has).
        Ok(mut child) => {
            std::thread::spawn(move || {
                let _ = child.wait();
                std::thread::sleep(Duration::from_secs(10).saturating_sub(started.elapsed()));
                let _ = std::fs::remove_dir_all(&dir);
            });
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&dir);
            eprintln!("tetray view: cannot start {program}: {e}; open the address above");
        }
    }
}

/// The page that sends the browser on to `url`.
fn redirect_html(url: &str) -> String {
    let url = url.replace('&', "&amp;").replace('"', "&quot;").replace('<', "&lt;").replace('>', "&gt;");
    format!(
        "<!doctype html>\n<html><head><meta charset=\"utf-8\">\n<meta http-equiv=\"refresh\" content=\"0;url={url}\">\n\
         <title>tetray view</title></head>\n<body><p>Opening <a href=\"{url}\">the tetray viewer</a>.</p></body></html>\n"
    )
}

/// Writes [`redirect_html`] to `tetray-view-RANDOM/open.html` under the temporary directory: on Unix the
/// directory is made with mode 0700 and the file with 0600, both new (never an existing one). Returns
/// (directory, file).
fn write_redirect_file(url: &str) -> std::io::Result<(std::path::PathBuf, std::path::PathBuf)> {
    use std::io::Write;
    let dir = std::env::temp_dir().join(format!("tetray-view-{}", random_hex(8)));
    let mut builder = std::fs::DirBuilder::new();
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};
        builder.mode(0o700);
        options.mode(0o600);
    }
    builder.create(&dir)?;
    let file = dir.join("open.html");
    let written = options.open(&file).and_then(|mut f| f.write_all(redirect_html(url).as_bytes()));
    if let Err(e) = written {
        let _ = std::fs::remove_dir_all(&dir);
        return Err(e);
    }
    Ok((dir, file))
}

fn router(app: Arc<App>) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/api/meta", get(meta))
        .route("/api/state", get(state))
        .route("/api/screenshot", get(screenshot))
        .route("/ws", get(ws))
        .route("/{file}", get(asset))
        .layer(axum::middleware::from_fn_with_state(app.clone(), guard))
        // No route reads a body; this bounds what a client can make the server buffer.
        .layer(axum::extract::DefaultBodyLimit::max(64 * 1024))
        .with_state(app)
}

fn refuse(status: StatusCode, message: &str) -> Response {
    (status, [(header::CONTENT_TYPE, "text/plain; charset=utf-8")], format!("{message}\n")).into_response()
}

/// Equal strings, in a time that depends only on their lengths.
fn same_token(given: &[u8], token: &[u8]) -> bool {
    given.len() == token.len() && given.iter().zip(token).fold(0u8, |acc, (a, b)| acc | (a ^ b)) == 0
}

/// How a request presented its token.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Presented {
    /// In the query or the `Authorization` header: the requester knows the token.
    Explicit,
    /// The cookie: the browser adds it to whatever it sends here, whoever asked.
    Cookie,
}

fn presented_token<'a>(headers: &'a HeaderMap, query: Option<&'a str>, cookie: &str) -> Option<(&'a str, Presented)> {
    if let Some(q) = query {
        if let Some(t) = q.split('&').find_map(|kv| kv.strip_prefix("token=")) {
            return Some((t, Presented::Explicit));
        }
    }
    if let Some(v) = headers.get(header::AUTHORIZATION).and_then(|v| v.to_str().ok()) {
        if let Some(t) = v.strip_prefix("Bearer ") {
            return Some((t.trim(), Presented::Explicit));
        }
    }
    for v in headers.get_all(header::COOKIE) {
        let Ok(v) = v.to_str() else { continue };
        for pair in v.split(';') {
            if let Some((name, value)) = pair.trim().split_once('=') {
                if name == cookie {
                    return Some((value, Presented::Cookie));
                }
            }
        }
    }
    None
}

/// The checks of the module doc, then the headers every response carries, refusals included.
async fn guard(State(app): State<Arc<App>>, request: Request, next: Next) -> Response {
    let mut response = check(&app, request, next).await;
    // The page and its API hold a mesh the user opened: never cached, never framed or embedded elsewhere.
    let h = response.headers_mut();
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    h.insert(header::REFERRER_POLICY, HeaderValue::from_static("no-referrer"));
    h.insert(HeaderName::from_static("cross-origin-resource-policy"), HeaderValue::from_static("same-origin"));
    response
}

async fn check(app: &App, request: Request, next: Next) -> Response {
    let headers = request.headers();
    let host = headers.get(header::HOST).and_then(|v| v.to_str().ok()).map(str::to_ascii_lowercase);
    match host {
        Some(h) if app.hosts.contains(&h) => {}
        Some(_) => return refuse(StatusCode::FORBIDDEN, "the Host header does not name this server"),
        None => return refuse(StatusCode::FORBIDDEN, "a Host header is required"),
    }
    if let Some(origin) = headers.get(header::ORIGIN) {
        let allowed = origin
            .to_str()
            .ok()
            .and_then(|o| o.to_ascii_lowercase().strip_prefix("http://").map(str::to_string))
            .is_some_and(|o| app.hosts.contains(&o));
        if !allowed {
            return refuse(StatusCode::FORBIDDEN, "requests from other origins are refused");
        }
    }
    // Browsers send no Origin on plain <img>/<script> loads, and a page on another port of localhost is
    // same-site, so SameSite=Strict still sends the cookie: such requests are told apart by
    // `Sec-Fetch-Site` (`none` is a typed address or a bookmark). A token in the URL is the requester's
    // own, so it may come from anywhere (the redirect file the browser is opened on is a `file:` page).
    let fetch_site = headers.get("sec-fetch-site").map(|v| v.as_bytes().to_ascii_lowercase());
    let foreign = fetch_site.is_some_and(|site| site == b"cross-site" || site == b"same-site");
    match presented_token(headers, request.uri().query(), &app.cookie) {
        None => refuse(StatusCode::UNAUTHORIZED, "this viewer needs its token: open the address tetray view printed"),
        Some((t, _)) if !same_token(t.as_bytes(), app.token.as_bytes()) => refuse(StatusCode::FORBIDDEN, "wrong token"),
        Some((_, Presented::Cookie)) if foreign => {
            refuse(StatusCode::FORBIDDEN, "requests from other sites are refused")
        }
        Some(_) => next.run(request).await,
    }
}

/// The page's Content-Security-Policy: its own modules, frames decoded from blobs, the style it injects,
/// its WebSocket.
const PAGE_CSP: &str =
    "default-src 'self'; img-src 'self' blob: data:; style-src 'self' 'unsafe-inline'; connect-src 'self' ws: wss:";

async fn index(State(app): State<Arc<App>>) -> Response {
    let cookie = format!("{}={}; HttpOnly; SameSite=Strict; Path=/", app.cookie, app.token);
    let cookie = HeaderValue::from_str(&cookie).expect("the token and cookie name are plain ASCII");
    match assets::get("index.html") {
        Some(a) => {
            let csp = (header::CONTENT_SECURITY_POLICY, HeaderValue::from_static(PAGE_CSP));
            (
                [(header::CONTENT_TYPE, HeaderValue::from_static(a.content_type)), (header::SET_COOKIE, cookie), csp],
                a.bytes,
            )
                .into_response()
        }
        None => refuse(StatusCode::NOT_FOUND, "this build has no web/index.html"),
    }
}

async fn asset(axum::extract::Path(file): axum::extract::Path<String>) -> Response {
    match assets::get(&file) {
        Some(a) => ([(header::CONTENT_TYPE, a.content_type)], a.bytes).into_response(),
        None => refuse(StatusCode::NOT_FOUND, &format!("no file '{file}'")),
    }
}

fn json_response(value: &serde_json::Value) -> Response {
    ([(header::CONTENT_TYPE, "application/json")], value.to_string()).into_response()
}

async fn meta(State(app): State<Arc<App>>) -> Response {
    json_response(app.model.meta())
}

/// The state of `?session=ID`, the initial state without one; `Err` answers an unknown id.
fn session_state(app: &App, query: &HashMap<String, String>) -> Result<tetray::state::ViewState, Response> {
    let Some(id) = query.get("session") else { return Ok(app.model.initial_state().clone()) };
    let session = app.sessions.lock().unwrap_or_else(|e| e.into_inner()).get(id).and_then(Weak::upgrade);
    match session {
        Some(s) => Ok(s.state()),
        None => Err(refuse(StatusCode::NOT_FOUND, &format!("no session '{id}' (sessions end when their page closes)"))),
    }
}

async fn state(State(app): State<Arc<App>>, Query(query): Query<HashMap<String, String>>) -> Response {
    match session_state(&app, &query) {
        Ok(state) => json_response(&state.to_value()),
        Err(response) => response,
    }
}

async fn screenshot(State(app): State<Arc<App>>, Query(query): Query<HashMap<String, String>>) -> Response {
    let state = match session_state(&app, &query) {
        Ok(state) => state,
        Err(response) => return response,
    };
    let side = |key: &str, default: u32| -> Result<u32, Response> {
        match query.get(key) {
            None => Ok(default),
            Some(v) => v
                .parse::<u32>()
                .map_err(|_| refuse(StatusCode::BAD_REQUEST, &format!("{key}={v}: expected a whole number of pixels"))),
        }
    };
    let (width, height) = match (side("width", state.size.width), side("height", state.size.height)) {
        (Ok(w), Ok(h)) => (w, h),
        (Err(r), _) | (_, Err(r)) => return r,
    };
    let Ok(_permit) = app.screenshots.try_acquire() else {
        return refuse(
            StatusCode::TOO_MANY_REQUESTS,
            "another screenshot is being rendered; try again when it is done",
        );
    };
    let worker = app.clone();
    let task =
        tokio::task::spawn_blocking(move || screenshot_png(&worker.model, &state, width, height, &worker.limits, None));
    match task.await {
        Ok(Ok((png, _))) => ([(header::CONTENT_TYPE, "image/png")], png).into_response(),
        Ok(Err(message)) => refuse(StatusCode::BAD_REQUEST, &message),
        Err(_) => refuse(StatusCode::INTERNAL_SERVER_ERROR, "the screenshot failed"),
    }
}

async fn ws(State(app): State<Arc<App>>, upgrade: WebSocketUpgrade) -> Response {
    // Messages over the protocol's limit get an `error` reply; twice that closes the connection.
    let cap = app.limits.max_message_bytes.saturating_mul(2);
    let Ok(slot) = app.session_slots.clone().try_acquire_owned() else {
        return refuse(
            StatusCode::SERVICE_UNAVAILABLE,
            "too many viewer sessions are open; close a page of this viewer and reload",
        );
    };
    upgrade.max_message_size(cap).max_frame_size(cap).on_upgrade(move |socket| pump(app, socket, slot))
}

/// Connects one WebSocket to a new session: outgoing messages through a channel to the socket, incoming
/// text to a thread that calls [`Session::handle_text`] (which may take a while: histograms, parsing),
/// so the runtime never waits on the engine.
/// `slot` is held until the session is dropped.
async fn pump(app: Arc<App>, mut socket: WebSocket, slot: tokio::sync::OwnedSemaphorePermit) {
    let (to_socket, mut outgoing) = tokio::sync::mpsc::unbounded_channel::<Outgoing>();
    let session = Arc::new(Session::with_limits(
        app.model.clone(),
        app.limits.clone(),
        Box::new(move |m| {
            let _ = to_socket.send(m);
        }),
    ));
    let id = session.id().to_string();
    app.sessions.lock().unwrap_or_else(|e| e.into_inner()).insert(id.clone(), Arc::downgrade(&session));
    // Bounded: a full queue makes the pump wait (off any thread: `send` is awaited) before reading more.
    let (to_session, mut incoming) = tokio::sync::mpsc::channel::<Message>(INCOMING_QUEUE);
    let worker = {
        let app = app.clone();
        std::thread::Builder::new().name("tetray-view session".into()).spawn(move || {
            while let Some(message) = incoming.blocking_recv() {
                match message {
                    Message::Text(text) => session.handle_text(&text),
                    Message::Binary(bytes) => session.handle_binary(&bytes),
                    _ => {}
                }
            }
            app.sessions.lock().unwrap_or_else(|e| e.into_inner()).remove(session.id());
            // The session (its render threads) ends here, off the runtime; then its slot is free.
            drop(session);
            drop(slot);
        })
    };
    if worker.is_err() {
        app.sessions.lock().unwrap_or_else(|e| e.into_inner()).remove(&id);
        return;
    }
    loop {
        tokio::select! {
            message = socket.recv() => match message {
                Some(Ok(m @ (Message::Text(_) | Message::Binary(_)))) => {
                    if to_session.send(m).await.is_err() {
                        break;
                    }
                }
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => break,
                Some(Ok(_)) => {}
            },
            out = outgoing.recv() => {
                let Some(out) = out else { break };
                let message = match out {
                    Outgoing::Text(text) => Message::Text(text.into()),
                    Outgoing::Binary(bytes) => Message::Binary(bytes.into()),
                };
                if socket.send(message).await.is_err() {
                    break;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_host_name_comes_from_the_file_then_the_environment() {
        assert_eq!(hostname_from(Some("Box-1.lan\n"), Some("other")), Some("box-1.lan".into()));
        assert_eq!(hostname_from(Some("\n"), Some("other")), Some("other".into()));
        assert_eq!(hostname_from(None, Some("bad name")), None);
        assert_eq!(hostname_from(Some("-x"), None), None);
        assert_eq!(hostname_from(None, None), None);
    }

    #[test]
    fn the_redirect_file_is_private_and_leads_to_the_url() {
        let url = "http://127.0.0.1:8080/?token=0123456789abcdef&x=\"<";
        let (dir, file) = write_redirect_file(url).unwrap();
        let html = std::fs::read_to_string(&file).unwrap();
        let escaped = "http://127.0.0.1:8080/?token=0123456789abcdef&amp;x=&quot;&lt;";
        assert!(html.contains(&format!("<meta http-equiv=\"refresh\" content=\"0;url={escaped}\">")), "{html}");
        assert!(html.contains(&format!("<a href=\"{escaped}\">")), "{html}");
        assert!(dir.starts_with(std::env::temp_dir()) && file.starts_with(&dir));
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            assert_eq!(std::fs::metadata(&dir).unwrap().permissions().mode() & 0o777, 0o700);
            assert_eq!(std::fs::metadata(&file).unwrap().permissions().mode() & 0o777, 0o600);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
