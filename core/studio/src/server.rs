//! Starting and stopping the studio's HTTP server on its own runtime (never an RT thread).

use std::net::SocketAddr;
use std::sync::Arc;

use crate::StudioError;
use crate::backend::Backend;
use crate::config::StudioConfig;
use crate::routes::{AppState, router};
use crate::sim_run::Hub;

/// A running studio; dropping it stops the server.
pub struct Studio {
    addr: SocketAddr,
    token: Option<String>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    runtime: Option<tokio::runtime::Runtime>,
}

impl Studio {
    /// Validates `config`, binds and serves in the background.
    pub fn start(config: StudioConfig, backend: Arc<dyn Backend>) -> Result<Self, StudioError> {
        config.validate()?;
        let listener =
            std::net::TcpListener::bind(config.bind).map_err(|source| StudioError::Bind {
                addr: config.bind.to_string(),
                source,
            })?;
        let addr = listener.local_addr().map_err(|source| StudioError::Bind {
            addr: config.bind.to_string(),
            source,
        })?;
        listener
            .set_nonblocking(true)
            .map_err(|source| StudioError::Bind {
                addr: addr.to_string(),
                source,
            })?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("studio-http")
            .enable_all()
            .build()
            .map_err(StudioError::Runtime)?;
        let token = config.token.clone();
        let state = AppState {
            config: Arc::new(config),
            backend,
            hub: Arc::new(Hub::default()),
        };
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let listener = {
            let _guard = runtime.enter();
            tokio::net::TcpListener::from_std(listener).map_err(|source| StudioError::Bind {
                addr: addr.to_string(),
                source,
            })?
        };
        let app = router(state);
        runtime.spawn(async move {
            let _ = axum::serve(listener, app)
                .with_graceful_shutdown(async {
                    let _ = rx.await;
                })
                .await;
        });
        Ok(Self {
            addr,
            token,
            shutdown: Some(tx),
            runtime: Some(runtime),
        })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The token requests must carry, if any.
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }

    /// The page's URL (with the token, to open in a browser).
    pub fn url(&self) -> String {
        match &self.token {
            Some(t) => format!("http://{}/?token={t}", self.addr),
            None => format!("http://{}/", self.addr),
        }
    }

    /// Blocks until Ctrl-C or SIGTERM.
    pub fn wait_for_signal(&self) {
        if let Some(rt) = &self.runtime {
            rt.block_on(async {
                let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = async { match term.as_mut() { Some(t) => { t.recv().await; } None => std::future::pending::<()>().await } } => {}
                }
            });
        }
    }
}

impl Drop for Studio {
    fn drop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_timeout(std::time::Duration::from_secs(2));
        }
    }
}

/// Starts the studio, calls `ready` with it (to print its URL), and serves until a signal.
pub fn serve(
    config: StudioConfig,
    backend: Arc<dyn Backend>,
    ready: impl FnOnce(&Studio),
) -> Result<(), StudioError> {
    let studio = Studio::start(config, backend)?;
    ready(&studio);
    studio.wait_for_signal();
    Ok(())
}
