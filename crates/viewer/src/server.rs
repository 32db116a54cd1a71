//! The HTTP side: the embedded page, a small JSON API and a WebSocket of frames.
//!
//! # Routes
//! | route | |
//! |---|---|
//! | `GET /`, `/app.js`, `/style.css` | the embedded page |
//! | `GET /api/state` | scene info, settings, choices, camera, connected tabs |
//! | `POST /api/settings` | new [`Settings`] (all fields) → restart |
//! | `POST /api/camera` | `{"op": "orbit"\|"pan", "dx", "dy"}`, `{"op": "zoom", "steps"}`, `{"op": "reset"}` → restart |
//! | `POST /api/focus` | `{"x", "y"}`: focal distance from the surface at that pixel → restart |
//! | `GET /api/pixel?x&y` | samples, mean, standard error of a pixel |
//! | `GET /api/bvh?depth` | the BVH's boxes at a depth, projected to line segments in pixels |
//! | `POST /api/save-camera` | writes `<scene>_cam_settings.txt` in the working folder (CS184's `D`) |
//! | `GET /api/camera.txt` | that file's text |
//! | `GET /api/image.png`, `/api/image.exr` | the full-resolution image so far |
//! | `GET /api/stream` | WebSocket: one binary message per frame (see [`encode_frame`]) |
//!
//! # Safety
//! Only these routes exist; no request names a file. Any path holding `..`, an encoded dot or
//! slash (`%2e`, `%2f`, `%5c`) or a backslash is refused with 400 before routing. When the
//! server listens on a loopback address, requests whose `Host` is not a loopback name are
//! refused with 403 (a web page elsewhere cannot reach the viewer by DNS rebinding), and so are
//! requests whose `Origin` is another site (cross-site form posts, WebSockets). Request
//! bodies are limited to [`MAX_BODY`] bytes and WebSocket messages from the page to
//! [`MAX_WS_MESSAGE`]. Every tab sees the same render and camera: the page shows how many tabs
//! share it.
use crate::engine::{Engine, Frame, Settings, View};
use crate::orbit::{Orbit, project_box};
use axum::Router;
use axum::body::Body;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{DefaultBodyLimit, Query, Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use pathtracer_render::Camera;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use tokio::sync::watch;

/// Largest request body accepted (bytes).
pub const MAX_BODY: usize = 16 * 1024;
/// Largest WebSocket message accepted from the page (bytes).
pub const MAX_WS_MESSAGE: usize = 4 * 1024;
/// Most boxes `/api/bvh` returns (the deepest levels of large scenes have more).
pub const MAX_BVH_BOXES: usize = 8192;

const INDEX_HTML: &str = include_str!("../static/index.html");
const APP_JS: &str = include_str!("../static/app.js");
const STYLE_CSS: &str = include_str!("../static/style.css");

/// The camera and settings every tab shares.
#[derive(Clone, Debug)]
struct View3 {
    orbit: Orbit,
    /// Whether the user has moved the camera (until then the scene's own camera is used as is,
    /// with any roll it has).
    moved: bool,
    settings: Settings,
}

/// The server's state.
pub struct AppState {
    engine: Engine,
    view: Mutex<View3>,
    frames: watch::Receiver<Option<Arc<Frame>>>,
    clients: AtomicUsize,
    /// Where "save camera" writes.
    camera_path: PathBuf,
    shutdown: watch::Receiver<bool>,
}

impl AppState {
    /// State around an opened engine. `frames` receives the engine's frames (see
    /// [`frame_channel`]); `settings` are those the engine started with; `camera_dir` is where
    /// "save camera" writes `<scene>_cam_settings.txt`; `shutdown` turns true when the server
    /// stops (open WebSockets close then).
    #[must_use]
    pub fn new(
        engine: Engine,
        settings: Settings,
        frames: watch::Receiver<Option<Arc<Frame>>>,
        camera_dir: PathBuf,
        shutdown: watch::Receiver<bool>,
    ) -> Self {
        let orbit = Orbit::from_camera(engine.initial_camera());
        let stem = engine.info().name.rsplit_once('.').map_or(engine.info().name.clone(), |(s, _)| s.to_string());
        Self {
            view: Mutex::new(View3 { orbit, moved: false, settings }),
            engine,
            frames,
            clients: AtomicUsize::new(0),
            camera_path: camera_dir.join(format!("{stem}_cam_settings.txt")),
            shutdown,
        }
    }

    fn camera(&self, v: &View3) -> Camera {
        let base = self.engine.initial_camera();
        let mut c = if v.moved { v.orbit.apply(base) } else { base.clone() };
        c.lens.radius = v.settings.lens_radius;
        c.lens.focal_distance = v.settings.focal_distance;
        c
    }

    fn restart(&self, v: &View3) -> Result<u64, String> {
        self.engine.restart(&self.camera(v), &v.settings)
    }

    /// The engine (for the caller to stop it).
    #[must_use]
    pub fn engine(&self) -> &Engine {
        &self.engine
    }
}

/// A channel for the engine's frames: give the sender's closure to [`Engine::open`].
pub fn frame_channel() -> (impl Fn(Frame) + Send + Sync + 'static, watch::Receiver<Option<Arc<Frame>>>) {
    let (tx, rx) = watch::channel(None);
    (
        move |f: Frame| {
            tx.send_replace(Some(Arc::new(f)));
        },
        rx,
    )
}

/// Whether `host` (a `Host` header, with or without port) names this machine's loopback.
#[must_use]
pub fn is_loopback_host(host: &str) -> bool {
    let name = if let Some(rest) = host.strip_prefix('[') {
        rest.split(']').next().unwrap_or("")
    } else {
        host.rsplit_once(':').map_or(host, |(n, _)| n)
    };
    name.eq_ignore_ascii_case("localhost") || name.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// Whether a request path tries to leave the routes (`..`, encoded dots, slashes, backslashes).
#[must_use]
pub fn is_traversal(path: &str) -> bool {
    let lower = path.to_ascii_lowercase();
    lower.contains("..")
        || lower.contains("%2e")
        || lower.contains("%2f")
        || lower.contains("%5c")
        || lower.contains('\\')
}

/// Whether an `Origin` header names the page this server serves (`http://HOST`): other web
/// pages could otherwise drive the viewer with simple cross-site requests or read the frames
/// over a WebSocket (which the same-origin policy does not cover).
#[must_use]
pub fn same_origin(origin: &str, host: Option<&str>) -> bool {
    host.is_some_and(|h| origin.strip_prefix("http://").or_else(|| origin.strip_prefix("https://")) == Some(h))
}

fn error(status: StatusCode, message: impl Into<String>) -> Response {
    (status, axum::Json(json!({ "error": message.into() }))).into_response()
}

/// The router. `loopback_only`: refuse requests whose `Host` is not a loopback name.
pub fn router(state: Arc<AppState>, loopback_only: bool) -> Router {
    let guard = move |req: Request, next: Next| async move {
        let raw = req.uri().path().to_string();
        if is_traversal(&raw) || req.uri().query().is_some_and(is_traversal) {
            return error(StatusCode::BAD_REQUEST, "path traversal refused");
        }
        let host = req.headers().get(header::HOST).and_then(|h| h.to_str().ok());
        if loopback_only && req.headers().contains_key(header::HOST) && !host.is_some_and(is_loopback_host) {
            return error(StatusCode::FORBIDDEN, "this viewer only answers requests for localhost");
        }
        if let Some(origin) = req.headers().get(header::ORIGIN)
            && !same_origin(origin.to_str().unwrap_or(""), host)
        {
            return error(StatusCode::FORBIDDEN, "requests from other web pages are refused");
        }
        next.run(req).await
    };
    Router::new()
        .route("/", get(|| async { page(INDEX_HTML, "text/html; charset=utf-8") }))
        .route("/index.html", get(|| async { page(INDEX_HTML, "text/html; charset=utf-8") }))
        .route("/app.js", get(|| async { page(APP_JS, "text/javascript; charset=utf-8") }))
        .route("/style.css", get(|| async { page(STYLE_CSS, "text/css; charset=utf-8") }))
        .route("/api/state", get(get_state))
        .route("/api/settings", post(post_settings))
        .route("/api/camera", post(post_camera))
        .route("/api/focus", post(post_focus))
        .route("/api/pixel", get(get_pixel))
        .route("/api/bvh", get(get_bvh))
        .route("/api/save-camera", post(post_save_camera))
        .route("/api/camera.txt", get(get_camera_txt))
        .route("/api/image.png", get(get_png))
        .route("/api/image.exr", get(get_exr))
        .route("/api/stream", get(stream))
        .fallback(|| async { error(StatusCode::NOT_FOUND, "no such route") })
        .layer(DefaultBodyLimit::max(MAX_BODY))
        .layer(middleware::from_fn(guard))
        .with_state(state)
}

fn page(body: &'static str, content_type: &'static str) -> Response {
    let mut r = body.into_response();
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static("default-src 'self'; img-src 'self' blob: data:; connect-src 'self'"),
    );
    r
}

#[derive(Serialize)]
struct CameraJson {
    target: [f32; 3],
    eye: [f32; 3],
    phi: f32,
    theta: f32,
    r: f32,
}

fn names<T>(list: &[(&'static str, T)]) -> Vec<&'static str> {
    list.iter().map(|(n, _)| *n).collect()
}

fn state_json(s: &AppState) -> serde_json::Value {
    let v = s.view.lock().expect("view lock").clone();
    let cam = s.camera(&v);
    json!({
        "scene": s.engine.info(),
        "settings": v.settings,
        "choices": {
            "integrators": names(pathtracer_render::IntegratorKind::ALL),
            "directs": names(pathtracer_render::DirectStrategy::ALL),
            "samplers": crate::engine::sampler_names(),
            "tonemaps": pathtracer_film::Tonemap::NAMES,
            "views": names(View::ALL),
            "envmaps": s.engine.info().envmaps,
        },
        "camera": CameraJson {
            target: cam.target.to_array(),
            eye: cam.eye.to_array(),
            phi: v.orbit.phi,
            theta: v.orbit.theta,
            r: v.orbit.r,
        },
        "clients": s.clients.load(Ordering::Relaxed),
        "camera_file": s.camera_path.display().to_string(),
    })
}

async fn get_state(State(s): State<Arc<AppState>>) -> Response {
    axum::Json(state_json(&s)).into_response()
}

async fn post_settings(State(s): State<Arc<AppState>>, body: axum::body::Bytes) -> Response {
    let settings: Settings = match serde_json::from_slice(&body) {
        Ok(v) => v,
        Err(e) => return error(StatusCode::BAD_REQUEST, format!("settings: {e}")),
    };
    let mut v = s.view.lock().expect("view lock");
    let old = std::mem::replace(&mut v.settings, settings);
    if let Err(e) = s.restart(&v) {
        v.settings = old;
        return error(StatusCode::BAD_REQUEST, e);
    }
    drop(v);
    axum::Json(state_json(&s)).into_response()
}

/// A camera move.
#[derive(Debug, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case", deny_unknown_fields)]
enum CameraOp {
    Orbit { dx: f32, dy: f32 },
    Pan { dx: f32, dy: f32 },
    Zoom { steps: f32 },
    Reset,
}

async fn post_camera(State(s): State<Arc<AppState>>, body: axum::body::Bytes) -> Response {
    let op: CameraOp = match serde_json::from_slice(&body) {
        Ok(v) => v,
        Err(e) => return error(StatusCode::BAD_REQUEST, format!("camera: {e}")),
    };
    let finite = |v: &[f32]| v.iter().all(|x| x.is_finite() && x.abs() < 1e6);
    let ok = match &op {
        CameraOp::Orbit { dx, dy } | CameraOp::Pan { dx, dy } => finite(&[*dx, *dy]),
        CameraOp::Zoom { steps } => finite(&[*steps]),
        CameraOp::Reset => true,
    };
    if !ok {
        return error(StatusCode::BAD_REQUEST, "camera: deltas must be finite numbers below 10⁶");
    }
    let info = s.engine.info();
    let (w, h) = (info.width, info.height);
    let mut v = s.view.lock().expect("view lock");
    match op {
        CameraOp::Orbit { dx, dy } => v.orbit.rotate(dx, dy, w, h),
        CameraOp::Pan { dx, dy } => {
            let sd = s.engine.initial_camera().screen_dist;
            v.orbit.pan(dx, dy, sd);
        }
        CameraOp::Zoom { steps } => v.orbit.zoom(steps),
        CameraOp::Reset => v.orbit = Orbit::from_camera(s.engine.initial_camera()),
    }
    v.moved = !matches!(op, CameraOp::Reset);
    let generation = s.restart(&v);
    drop(v);
    match generation {
        Ok(g) => axum::Json(json!({ "generation": g, "state": state_json(&s) })).into_response(),
        Err(e) => error(StatusCode::BAD_REQUEST, e),
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Point {
    x: f32,
    y: f32,
}

async fn post_focus(State(s): State<Arc<AppState>>, body: axum::body::Bytes) -> Response {
    let p: Point = match serde_json::from_slice(&body) {
        Ok(v) => v,
        Err(e) => return error(StatusCode::BAD_REQUEST, format!("focus: {e}")),
    };
    let mut v = s.view.lock().expect("view lock");
    let cam = s.camera(&v);
    if !(p.x >= 0.0 && p.y >= 0.0 && p.x < cam.width as f32 && p.y < cam.height as f32) {
        return error(StatusCode::BAD_REQUEST, "focus: the point is outside the image");
    }
    let Some(d) = s.engine.focus_distance(&cam, p.x, p.y) else {
        return error(StatusCode::UNPROCESSABLE_ENTITY, "focus: nothing is hit at that pixel");
    };
    v.settings.focal_distance = d;
    let r = s.restart(&v);
    drop(v);
    match r {
        Ok(_) => axum::Json(json!({ "focal_distance": d, "state": state_json(&s) })).into_response(),
        Err(e) => error(StatusCode::BAD_REQUEST, e),
    }
}

#[derive(Debug, Deserialize)]
struct PixelQuery {
    x: u32,
    y: u32,
}

async fn get_pixel(State(s): State<Arc<AppState>>, Query(q): Query<PixelQuery>) -> Response {
    match s.engine.pixel(q.x, q.y) {
        Some(p) => axum::Json(p).into_response(),
        None => error(StatusCode::NOT_FOUND, "no such pixel in the full-resolution image (yet)"),
    }
}

#[derive(Debug, Deserialize)]
struct BvhQuery {
    depth: usize,
}

async fn get_bvh(State(s): State<Arc<AppState>>, Query(q): Query<BvhQuery>) -> Response {
    let info = s.engine.info();
    let depth = q.depth.min(info.bvh_depth);
    let cam = {
        let v = s.view.lock().expect("view lock");
        s.camera(&v)
    };
    let boxes = s.engine.bvh_boxes(depth);
    let total = boxes.len();
    let list: Vec<_> = boxes
        .iter()
        .take(MAX_BVH_BOXES)
        .map(|(b, n)| json!({ "prims": n, "segments": project_box(&cam, b) }))
        .collect();
    axum::Json(json!({
        "depth": depth,
        "max_depth": info.bvh_depth,
        "nodes": total,
        "prims": boxes.iter().map(|b| u64::from(b.1)).sum::<u64>(),
        "truncated": total > MAX_BVH_BOXES,
        "boxes": list,
    }))
    .into_response()
}

fn camera_text(s: &AppState) -> String {
    let v = s.view.lock().expect("view lock");
    let info = s.engine.info();
    s.camera(&v).to_cs184_settings(info.znear, info.zfar)
}

async fn post_save_camera(State(s): State<Arc<AppState>>) -> Response {
    let text = camera_text(&s);
    match std::fs::write(&s.camera_path, &text) {
        Ok(()) => axum::Json(json!({ "path": s.camera_path.display().to_string(), "text": text })).into_response(),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, format!("{}: cannot write: {e}", s.camera_path.display())),
    }
}

async fn get_camera_txt(State(s): State<Arc<AppState>>) -> Response {
    let mut r = camera_text(&s).into_response();
    r.headers_mut().insert(header::CONTENT_TYPE, HeaderValue::from_static("text/plain; charset=utf-8"));
    r
}

fn download(bytes: Vec<u8>, content_type: &'static str, name: &str) -> Response {
    let mut r = Response::new(Body::from(bytes));
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    if let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{name}\"")) {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    r
}

fn stem(s: &AppState) -> String {
    let name = &s.engine.info().name;
    name.rsplit_once('.').map_or(name.clone(), |(a, _)| a.to_string()).replace('"', "")
}

async fn get_png(State(s): State<Arc<AppState>>) -> Response {
    let st = s.clone();
    match tokio::task::spawn_blocking(move || st.engine.png_bytes()).await {
        Ok(b) if !b.is_empty() => download(b, "image/png", &format!("{}.png", stem(&s))),
        _ => error(StatusCode::SERVICE_UNAVAILABLE, "no full-resolution image yet"),
    }
}

async fn get_exr(State(s): State<Arc<AppState>>) -> Response {
    let st = s.clone();
    match tokio::task::spawn_blocking(move || st.engine.exr_bytes()).await {
        Ok(Ok(b)) => download(b, "image/x-exr", &format!("{}.exr", stem(&s))),
        Ok(Err(e)) => error(StatusCode::SERVICE_UNAVAILABLE, e),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
    }
}

/// A frame as one binary WebSocket message: the length of a JSON header (u32, little-endian),
/// the header (the [`Frame`]'s fields but the pixels, plus `clients`), then the RGBA bytes.
#[must_use]
pub fn encode_frame(f: &Frame, clients: usize) -> Vec<u8> {
    let mut header = serde_json::to_value(f).unwrap_or_default();
    header["clients"] = json!(clients);
    let header = header.to_string().into_bytes();
    let mut out = Vec::with_capacity(4 + header.len() + f.rgba8.len());
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(&header);
    out.extend_from_slice(&f.rgba8);
    out
}

async fn stream(State(s): State<Arc<AppState>>, ws: WebSocketUpgrade) -> Response {
    ws.max_message_size(MAX_WS_MESSAGE).max_frame_size(MAX_WS_MESSAGE).on_upgrade(move |socket| run_socket(s, socket))
}

async fn run_socket(s: Arc<AppState>, mut socket: WebSocket) {
    s.clients.fetch_add(1, Ordering::Relaxed);
    let mut frames = s.frames.clone();
    let mut shutdown = s.shutdown.clone();
    frames.mark_changed();
    loop {
        tokio::select! {
            changed = frames.changed() => {
                if changed.is_err() {
                    break;
                }
                let f = frames.borrow_and_update().clone();
                if let Some(f) = f {
                    let bytes = encode_frame(&f, s.clients.load(Ordering::Relaxed));
                    if socket.send(Message::Binary(bytes.into())).await.is_err() {
                        break;
                    }
                }
            }
            msg = socket.recv() => match msg {
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => break,
                Some(Ok(_)) => {}
            },
            _ = shutdown.changed() => {
                let _ = socket.send(Message::Close(None)).await;
                break;
            }
        }
    }
    s.clients.fetch_sub(1, Ordering::Relaxed);
}

/// How to serve.
#[derive(Clone, Debug)]
pub struct ServeOptions {
    /// Address to listen on (`127.0.0.1` by default).
    pub host: String,
    /// Port (0: any free one).
    pub port: u16,
    /// Open the page in the default browser.
    pub open: bool,
}

/// Errors of serving.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The address could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// host:port.
        addr: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The runtime or the server failed.
    #[error("server: {0}")]
    Io(#[from] std::io::Error),
}

/// Serves `state` until Ctrl-C, printing the URL (and a warning when the host is not loopback).
///
/// # Errors
/// If the address cannot be bound or the runtime cannot start.
pub fn serve(
    make_state: impl FnOnce(watch::Receiver<bool>) -> AppState,
    opts: &ServeOptions,
) -> Result<(), ServeError> {
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    rt.block_on(async {
        let addr = format!("{}:{}", opts.host, opts.port);
        let listener = tokio::net::TcpListener::bind(&addr)
            .await
            .map_err(|source| ServeError::Bind { addr: addr.clone(), source })?;
        let local = listener.local_addr()?;
        let loopback = local.ip().is_loopback();
        if !loopback {
            eprintln!(
                "warning: listening on {local}: anyone who can reach this address can see the scene and use this \
                 machine's CPU (the viewer has no authentication); use the default 127.0.0.1 and an SSH tunnel instead"
            );
        }
        // Listen for Ctrl-C before the URL is printed, so that no SIGINT goes unhandled.
        #[cfg(unix)]
        let mut sigint = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::interrupt())?;
        let (stop_tx, stop_rx) = watch::channel(false);
        let state = Arc::new(make_state(stop_rx));
        let host = if local.ip().is_unspecified() { "127.0.0.1".to_string() } else { local.ip().to_string() };
        let host = if host.contains(':') { format!("[{host}]") } else { host };
        let url = format!("http://{host}:{}/", local.port());
        println!("viewer: {url} (Ctrl-C stops)");
        if opts.open {
            open_browser(&url);
        }
        let app = router(state.clone(), loopback);
        let shutdown = async move {
            #[cfg(unix)]
            sigint.recv().await;
            #[cfg(not(unix))]
            let _ = tokio::signal::ctrl_c().await;
            eprintln!("viewer: stopping");
            let _ = stop_tx.send(true);
        };
        axum::serve(listener, app).with_graceful_shutdown(shutdown).await?;
        state.engine.cancel();
        Ok(())
    })
}

/// Opens `url` in the desktop's browser, if there is one (failure is only reported).
fn open_browser(url: &str) {
    let cmd = if cfg!(target_os = "macos") {
        std::process::Command::new("open").arg(url).spawn()
    } else if cfg!(windows) {
        std::process::Command::new("cmd").args(["/C", "start", "", url]).spawn()
    } else {
        std::process::Command::new("xdg-open").arg(url).spawn()
    };
    if let Err(e) = cmd {
        eprintln!("viewer: could not open a browser ({e}); open {url} yourself");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::SceneSource;
    use axum::http::Request;
    use http_body_util::BodyExt;
    use tower::ServiceExt;

    fn app() -> (Router, Arc<AppState>, tempdir::Dir) {
        let dir = tempdir::Dir::new();
        let source = SceneSource {
            path: std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.dae"),
            envmaps: Vec::new(),
            width: 64,
            height: 48,
            camera_file: None,
            bvh: Default::default(),
            threads: Some(1),
        };
        let (on_frame, frames) = frame_channel();
        let (engine, settings) = Engine::open(
            &source,
            Settings { spp: 2, max_depth: 1, focal_distance: 0.0, ..Settings::default() },
            on_frame,
        )
        .unwrap();
        let (_tx, rx) = watch::channel(false);
        let state = Arc::new(AppState::new(engine, settings, frames, dir.0.clone(), rx));
        (router(state.clone(), true), state, dir)
    }

    mod tempdir {
        pub struct Dir(pub std::path::PathBuf);
        impl Dir {
            pub fn new() -> Self {
                let p = std::env::temp_dir().join(format!(
                    "pathtracer-viewer-test-{}-{}",
                    std::process::id(),
                    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos()
                ));
                std::fs::create_dir_all(&p).unwrap();
                Self(p)
            }
        }
        impl Drop for Dir {
            fn drop(&mut self) {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
    }

    async fn call(app: &Router, method: &str, uri: &str, body: &str) -> (StatusCode, Vec<u8>) {
        let req = Request::builder()
            .method(method)
            .uri(uri)
            .header(header::HOST, "127.0.0.1:8080")
            .header(header::CONTENT_TYPE, "application/json")
            .body(Body::from(body.to_string()))
            .unwrap();
        let resp = app.clone().oneshot(req).await.unwrap();
        let status = resp.status();
        (status, resp.into_body().collect().await.unwrap().to_bytes().to_vec())
    }

    fn json_of(b: &[u8]) -> serde_json::Value {
        serde_json::from_slice(b).unwrap()
    }

    #[tokio::test]
    async fn the_page_and_its_files_are_served() {
        let (app, _s, _d) = app();
        let (st, body) = call(&app, "GET", "/", "").await;
        assert_eq!(st, StatusCode::OK);
        assert!(String::from_utf8_lossy(&body).contains("<canvas"));
        assert_eq!(call(&app, "GET", "/app.js", "").await.0, StatusCode::OK);
        assert_eq!(call(&app, "GET", "/style.css", "").await.0, StatusCode::OK);
        assert_eq!(call(&app, "GET", "/Cargo.toml", "").await.0, StatusCode::NOT_FOUND);
    }

    #[tokio::test]
    async fn traversal_and_foreign_hosts_are_refused() {
        let (app, _s, _d) = app();
        for uri in ["/../Cargo.toml", "/%2e%2e/%2e%2e/etc/passwd", "/static/..%2fapp.js", "/%2E%2E/x", "/a%5c..%5cb"] {
            let (st, body) = call(&app, "GET", uri, "").await;
            assert_eq!(st, StatusCode::BAD_REQUEST, "{uri}");
            assert!(String::from_utf8_lossy(&body).contains("traversal"));
        }
        assert_eq!(call(&app, "GET", "/api/pixel?x=1&y=..%2f", "").await.0, StatusCode::BAD_REQUEST);
        let req = Request::builder().uri("/").header(header::HOST, "evil.example:8080").body(Body::empty()).unwrap();
        assert_eq!(app.clone().oneshot(req).await.unwrap().status(), StatusCode::FORBIDDEN);
        // Another web page's requests (its Origin) are refused, the page's own are not.
        let from = |origin: &str| {
            Request::builder()
                .method("POST")
                .uri("/api/camera")
                .header(header::HOST, "127.0.0.1:8080")
                .header(header::ORIGIN, origin)
                .body(Body::from(r#"{"op":"reset"}"#))
                .unwrap()
        };
        assert_eq!(app.clone().oneshot(from("http://evil.example")).await.unwrap().status(), StatusCode::FORBIDDEN);
        assert_eq!(app.clone().oneshot(from("http://127.0.0.1:9999")).await.unwrap().status(), StatusCode::FORBIDDEN);
        assert_eq!(app.clone().oneshot(from("http://127.0.0.1:8080")).await.unwrap().status(), StatusCode::OK);
        for host in ["localhost:1", "127.0.0.1", "[::1]:8080", "LOCALHOST"] {
            assert!(is_loopback_host(host), "{host}");
        }
        assert!(!is_loopback_host("127.0.0.1.evil.example") && !is_loopback_host("[::2]:80"));
    }

    #[tokio::test]
    async fn settings_are_validated_and_bodies_bounded() {
        let (app, s, _d) = app();
        let state = json_of(&call(&app, "GET", "/api/state", "").await.1);
        assert_eq!(state["scene"]["name"], "cornell.dae");
        assert_eq!(state["choices"]["integrators"][2], "normals");
        let mut settings = state["settings"].clone();
        settings["integrator"] = json!("normals");
        let (st, body) = call(&app, "POST", "/api/settings", &settings.to_string()).await;
        assert_eq!(st, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
        assert_eq!(s.view.lock().unwrap().settings.integrator, "normals");
        settings["integrator"] = json!("photon");
        let (st, body) = call(&app, "POST", "/api/settings", &settings.to_string()).await;
        assert_eq!(st, StatusCode::BAD_REQUEST);
        assert!(String::from_utf8_lossy(&body).contains("integrator"));
        assert_eq!(s.view.lock().unwrap().settings.integrator, "normals", "a bad change changes nothing");
        // A client cannot name a file: unknown fields are refused.
        settings["integrator"] = json!("path");
        settings["envmap_path"] = json!("/etc/passwd");
        assert_eq!(call(&app, "POST", "/api/settings", &settings.to_string()).await.0, StatusCode::BAD_REQUEST);
        let big = format!("{{\"op\":\"reset\",\"pad\":\"{}\"}}", "x".repeat(MAX_BODY + 1));
        assert_eq!(call(&app, "POST", "/api/camera", &big).await.0, StatusCode::PAYLOAD_TOO_LARGE);
    }

    #[tokio::test]
    async fn camera_moves_restart_and_save_camera_round_trips() {
        let (app, s, d) = app();
        let before = s.camera(&s.view.lock().unwrap());
        let (st, body) = call(&app, "POST", "/api/camera", r#"{"op":"orbit","dx":10,"dy":-5}"#).await;
        assert_eq!(st, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
        let after = s.camera(&s.view.lock().unwrap());
        assert!((after.eye - before.eye).length() > 1e-3);
        assert!(((after.eye - after.target).length() - before.target_distance()).abs() < 1e-3);
        assert_eq!(call(&app, "POST", "/api/camera", r#"{"op":"zoom","steps":1e30}"#).await.0, StatusCode::BAD_REQUEST);
        assert_eq!(call(&app, "POST", "/api/camera", r#"{"op":"fly"}"#).await.0, StatusCode::BAD_REQUEST);
        let (st, body) = call(&app, "POST", "/api/save-camera", "").await;
        assert_eq!(st, StatusCode::OK);
        let path = json_of(&body)["path"].as_str().unwrap().to_string();
        assert!(path.starts_with(d.0.to_str().unwrap()) && path.ends_with("cornell_cam_settings.txt"));
        let back = Camera::from_cs184_settings(&std::fs::read_to_string(&path).unwrap(), 64, 48).unwrap();
        let p = pathtracer_math::Vec2::new(5.0, 40.0);
        assert!((back.generate_ray(p).d - after.generate_ray(p).d).length() < 1e-5);
        assert_eq!(call(&app, "POST", "/api/camera", r#"{"op":"reset"}"#).await.0, StatusCode::OK);
        assert_eq!(s.camera(&s.view.lock().unwrap()), before);
    }

    #[tokio::test]
    async fn bvh_boxes_focus_and_pixels() {
        let (app, s, _d) = app();
        let bvh = json_of(&call(&app, "GET", "/api/bvh?depth=1", "").await.1);
        assert_eq!(bvh["prims"], s.engine.info().bvh_prims as u64);
        assert!(bvh["boxes"].as_array().unwrap().iter().all(|b| !b["segments"].as_array().unwrap().is_empty()));
        let deep = json_of(&call(&app, "GET", "/api/bvh?depth=999", "").await.1);
        assert_eq!(deep["depth"], deep["max_depth"]);
        let (st, body) = call(&app, "POST", "/api/focus", r#"{"x":32,"y":24}"#).await;
        assert_eq!(st, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
        assert!(json_of(&body)["focal_distance"].as_f64().unwrap() > 0.0);
        assert_eq!(call(&app, "POST", "/api/focus", r#"{"x":-1,"y":24}"#).await.0, StatusCode::BAD_REQUEST);
        // Wait for a full-resolution pass, then inspect a pixel.
        let mut frames = s.frames.clone();
        loop {
            frames.changed().await.unwrap();
            if frames.borrow().as_ref().is_some_and(|f| f.done) {
                break;
            }
        }
        let px = json_of(&call(&app, "GET", "/api/pixel?x=32&y=24", "").await.1);
        assert!((1..=2).contains(&px["samples"].as_u64().unwrap()), "{px}");
        assert_eq!(call(&app, "GET", "/api/pixel?x=640&y=24", "").await.0, StatusCode::NOT_FOUND);
        let (st, png) = call(&app, "GET", "/api/image.png", "").await;
        assert_eq!((st, &png[1..4]), (StatusCode::OK, &b"PNG"[..]));
        let (st, exr) = call(&app, "GET", "/api/image.exr", "").await;
        assert_eq!((st, &exr[..4]), (StatusCode::OK, &[0x76, 0x2f, 0x31, 0x01][..]));
        let f = frames.borrow().clone().unwrap();
        let msg = encode_frame(&f, 3);
        let n = u32::from_le_bytes(msg[..4].try_into().unwrap()) as usize;
        let header = json_of(&msg[4..4 + n]);
        assert_eq!((header["width"].as_u64(), header["clients"].as_u64()), (Some(64), Some(3)));
        assert_eq!(msg.len() - 4 - n, 64 * 48 * 4);
    }
}
