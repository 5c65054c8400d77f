//! Starting and stopping the server: the HTTP runtime on a thread of its own, the
//! simulation loop of a live run, and the handle a closed loop publishes through.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use axum::body::Bytes;
use swarmsteer_core::Field;
use tokio::sync::{oneshot, watch};

use crate::live::{Live, State};
use crate::picture::FieldPicture;
use crate::watch::Watched;
use crate::{ServerError, api};

/// Largest request body accepted by default (1 MiB): a wall edit of thousands of
/// rectangles fits easily.
pub const DEFAULT_BODY_LIMIT: usize = 1 << 20;

/// Simulation ticks per second: the most frames a live run sends per second.
pub const TICKS_PER_S: f64 = 60.0;

/// Isocurve levels of the page's field picture (as in `swarmsteer field`).
const ISOCURVES: usize = 24;

/// How the server listens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServerConfig {
    /// Address to bind (port 0: any free port, see [`Server::local_addr`]).
    pub addr: SocketAddr,
    /// Largest request body, bytes; a larger one is answered with 413.
    pub body_limit: usize,
    /// Stop cleanly on Ctrl-C (SIGINT): [`Server::wait`] then returns.
    pub stop_on_ctrl_c: bool,
}

impl ServerConfig {
    /// Listen on `addr` with the default body limit, not stopping on Ctrl-C.
    pub fn new(addr: SocketAddr) -> Self {
        Self {
            addr,
            body_limit: DEFAULT_BODY_LIMIT,
            stop_on_ctrl_c: false,
        }
    }
}

/// What the server shows: a live run it steps itself, or a closed loop it watches.
pub(crate) enum Model {
    Live(Box<Live>),
    Watch(Box<Watched>),
}

impl Model {
    pub(crate) fn state(&self, positions: bool) -> State {
        match self {
            Model::Live(l) => l.state(positions),
            Model::Watch(w) => w.state(positions),
        }
    }

    pub(crate) fn frame(&self) -> Vec<u8> {
        match self {
            Model::Live(l) => l.frame(),
            Model::Watch(w) => w.frame(),
        }
    }

    pub(crate) fn field(&self) -> (Arc<Field<2>>, u32) {
        match self {
            Model::Live(l) => (Arc::clone(l.field()), l.field_version()),
            Model::Watch(w) => (Arc::clone(w.field()), w.field_version()),
        }
    }

    pub(crate) fn reach(&self) -> serde_json::Value {
        match self {
            Model::Live(l) => l.reach(),
            Model::Watch(w) => w.reach(),
        }
    }
}

/// What the HTTP handlers, the simulation loop and the watch handle share.
pub(crate) struct Shared {
    model: Mutex<Model>,
    frames: watch::Sender<Bytes>,
    picture: Mutex<Option<Arc<FieldPicture>>>,
    stop: AtomicBool,
    pub(crate) closing: watch::Sender<bool>,
    pub(crate) body_limit: usize,
}

impl Shared {
    fn new(model: Model, body_limit: usize) -> Self {
        let first = Bytes::from(model.frame());
        Self {
            model: Mutex::new(model),
            frames: watch::Sender::new(first),
            picture: Mutex::new(None),
            stop: AtomicBool::new(false),
            closing: watch::Sender::new(false),
            body_limit,
        }
    }

    /// The model, locked (a panic elsewhere while it was locked does not make it
    /// unusable: the data stays consistent between steps).
    pub(crate) fn lock(&self) -> MutexGuard<'_, Model> {
        self.model.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Send the model's current frame to every open page.
    pub(crate) fn publish(&self, model: &Model) {
        self.frames.send_replace(Bytes::from(model.frame()));
    }

    /// A receiver of the frames.
    pub(crate) fn frames(&self) -> watch::Receiver<Bytes> {
        self.frames.subscribe()
    }

    /// The page's picture of the current field, made once per field version.
    pub(crate) fn picture(&self) -> Arc<FieldPicture> {
        let (field, version) = self.lock().field();
        let mut cache = self.picture.lock().unwrap_or_else(|e| e.into_inner());
        match &*cache {
            Some(p) if p.version == version => Arc::clone(p),
            _ => {
                let p = Arc::new(FieldPicture::new(&field, version, ISOCURVES));
                *cache = Some(Arc::clone(&p));
                p
            }
        }
    }
}

/// A running server; dropping it stops it.
pub struct Server {
    addr: SocketAddr,
    shared: Arc<Shared>,
    shutdown: Option<oneshot::Sender<()>>,
    http: Option<JoinHandle<()>>,
    simulation: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Server {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Server").field("addr", &self.addr).finish()
    }
}

impl Server {
    /// Serve a live run: bind, start the HTTP runtime and the simulation loop, and
    /// return once the server listens.
    ///
    /// # Errors
    /// [`ServerError::Bind`] when the address cannot be bound, [`ServerError::Start`]
    /// when a thread or the runtime cannot be started.
    pub fn start_live(live: Live, config: ServerConfig) -> Result<Self, ServerError> {
        let mut server = Self::start(Model::Live(Box::new(live)), config)?;
        let shared = Arc::clone(&server.shared);
        let handle = std::thread::Builder::new()
            .name("swarmsteer-simulation".into())
            .spawn(move || simulation_loop(&shared))
            .map_err(ServerError::Start)?;
        server.simulation = Some(handle);
        Ok(server)
    }

    /// Serve a read-only view of a closed loop; the loop publishes through the
    /// returned [`WatchHandle`].
    ///
    /// # Errors
    /// As [`Server::start_live`].
    pub fn start_watch(
        watched: Watched,
        config: ServerConfig,
    ) -> Result<(Self, WatchHandle), ServerError> {
        let server = Self::start(Model::Watch(Box::new(watched)), config)?;
        let handle = WatchHandle {
            shared: Arc::clone(&server.shared),
        };
        Ok((server, handle))
    }

    fn start(model: Model, config: ServerConfig) -> Result<Self, ServerError> {
        let shared = Arc::new(Shared::new(model, config.body_limit));
        let app = api::router(Arc::clone(&shared));
        let (shutdown_tx, shutdown_rx) = oneshot::channel::<()>();
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let closing = shared.closing.clone();
        let addr = config.addr;
        let ctrl_c = config.stop_on_ctrl_c;
        let http = std::thread::Builder::new()
            .name("swarmsteer-http".into())
            .spawn(move || {
                let runtime = match tokio::runtime::Builder::new_multi_thread()
                    .worker_threads(2)
                    .thread_name("swarmsteer-http-worker")
                    .enable_all()
                    .build()
                {
                    Ok(r) => r,
                    Err(e) => {
                        let _ = ready_tx.send(Err(ServerError::Start(e)));
                        return;
                    }
                };
                runtime.block_on(async move {
                    let listener = match tokio::net::TcpListener::bind(addr).await {
                        Ok(l) => l,
                        Err(source) => {
                            let _ = ready_tx.send(Err(ServerError::Bind { addr, source }));
                            return;
                        }
                    };
                    let bound = listener.local_addr().map_err(ServerError::Start);
                    let _ = ready_tx.send(bound);
                    let stop = async move {
                        if ctrl_c {
                            tokio::select! {
                                _ = shutdown_rx => {}
                                _ = tokio::signal::ctrl_c() => {}
                            }
                        } else {
                            let _ = shutdown_rx.await;
                        }
                        // Close the WebSockets too.
                        closing.send_replace(true);
                    };
                    let _ = axum::serve(listener, app)
                        .with_graceful_shutdown(stop)
                        .await;
                });
                // Tasks still running (a page that does not close its socket) are
                // dropped with the runtime.
                runtime.shutdown_timeout(Duration::from_secs(1));
            })
            .map_err(ServerError::Start)?;
        let addr = match ready_rx.recv() {
            Ok(Ok(a)) => a,
            Ok(Err(e)) => {
                let _ = http.join();
                return Err(e);
            }
            Err(_) => {
                let _ = http.join();
                return Err(ServerError::Start(std::io::Error::other(
                    "the server thread ended before listening",
                )));
            }
        };
        Ok(Self {
            addr,
            shared,
            shutdown: Some(shutdown_tx),
            http: Some(http),
            simulation: None,
        })
    }

    /// The address the server listens on (with the port chosen when 0 was asked).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The page's address, `http://HOST:PORT/`.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// Wait until the server stops (on Ctrl-C with
    /// [`ServerConfig::stop_on_ctrl_c`]; otherwise never, unless its runtime ends).
    pub fn wait(mut self) {
        if let Some(h) = self.http.take() {
            let _ = h.join();
        }
        self.stop_simulation();
    }

    /// Stop the server: no new connections, open pages closed, the simulation loop
    /// ended; returns when everything has stopped.
    pub fn stop(mut self) {
        self.shutdown_now();
    }

    fn stop_simulation(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.simulation.take() {
            let _ = h.join();
        }
    }

    fn shutdown_now(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(h) = self.http.take() {
            let _ = h.join();
        }
        self.stop_simulation();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.shutdown_now();
    }
}

/// How a closed loop tells a read-only viewer what it sees.
#[derive(Clone)]
pub struct WatchHandle {
    shared: Arc<Shared>,
}

impl std::fmt::Debug for WatchHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("WatchHandle")
    }
}

impl WatchHandle {
    /// One observation and its answer (see [`Watched::observe`]); every open page
    /// gets a frame at once.
    pub fn observe(
        &self,
        field: &Arc<Field<2>>,
        positions: &[[f64; 2]],
        direction: [f64; 2],
        step: usize,
    ) {
        let mut model = self.shared.lock();
        if let Model::Watch(w) = &mut *model {
            w.observe(field, positions, direction, step);
        }
        self.shared.publish(&model);
    }
}

/// The simulation loop of a live run: [`TICKS_PER_S`] times a second, take the steps
/// owed at the run's speed and send a frame when anything changed.
fn simulation_loop(shared: &Shared) {
    let tick = Duration::from_secs_f64(1.0 / TICKS_PER_S);
    let mut owed = 0.0f64;
    let mut last = Instant::now();
    let mut sent = None;
    while !shared.stop.load(Ordering::Relaxed) {
        let began = Instant::now();
        let elapsed = (began - last).as_secs_f64();
        last = began;
        {
            let mut model = shared.lock();
            let Model::Live(live) = &mut *model else {
                return;
            };
            if live.running() {
                let rate = live.steps_per_s();
                // At most a quarter of a second behind: a slow step is not made up
                // for by a burst.
                owed = (owed + rate * elapsed).min(rate * 0.25 + 1.0);
                while owed >= 1.0 {
                    if !live.step_once() {
                        owed = 0.0;
                        break;
                    }
                    owed -= 1.0;
                    if began.elapsed() >= tick {
                        owed = owed.min(1.0);
                        break;
                    }
                }
            } else {
                owed = 0.0;
            }
            let now = (live.step_count(), live.state_version());
            if sent != Some(now) {
                sent = Some(now);
                shared.publish(&model);
            }
        }
        std::thread::sleep(tick.saturating_sub(began.elapsed()));
    }
}
