//! The Crazyradio path: [`RadioHub`] runs crazyflie-link (async, tokio) on its own runtime
//! threads, so the bridge's loop stays synchronous; each [`RadioTransport`] is one Crazyflie
//! (`radio://0/80/2M/E7E7E7E7E7`), several of them may share one radio and one hub may drive
//! several radios (the radio index is the URI's first field). The queues between the two sides
//! are bounded: a full queue drops the packet (counted), as the radio would lose it.
//! crazyflie-link's packet type owns a `Vec`, so this path allocates per packet inside the
//! library; the UDP path does not.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crazyflie_link::{Connection, LinkContext};

use crate::crtp::{DecodeError, Packet};
use crate::transport::{Received, Transport, TransportError};

const TO_RADIO: usize = 64;
const FROM_RADIO: usize = 256;

/// The async side: a tokio runtime and crazyflie-link's context (which shares each radio
/// between the links that use it).
pub struct RadioHub {
    rt: tokio::runtime::Runtime,
    ctx: Arc<LinkContext>,
}

/// One Crazyflie over a Crazyradio.
pub struct RadioTransport {
    uri: String,
    to_radio: tokio::sync::mpsc::Sender<crazyflie_link::Packet>,
    from_radio: Receiver<crazyflie_link::Packet>,
    closed: Arc<Mutex<Option<String>>>,
    dropped: Arc<AtomicU64>,
    _hub: Arc<RadioHub>,
    _conn: Arc<Connection>,
}

fn radio_err(uri: &str, reason: impl ToString) -> TransportError {
    TransportError::Radio {
        uri: uri.to_string(),
        reason: reason.to_string(),
    }
}

impl RadioHub {
    /// Starts the runtime (two worker threads).
    pub fn new() -> Result<Arc<RadioHub>, TransportError> {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("crazyradio")
            .enable_all()
            .build()
            .map_err(|e| radio_err("-", format!("cannot start the radio runtime: {e}")))?;
        Ok(Arc::new(RadioHub {
            rt,
            ctx: Arc::new(LinkContext::new()),
        }))
    }

    /// Opens `uri`, waiting at most `timeout` for the Crazyflie to answer.
    pub fn open(
        self: &Arc<Self>,
        uri: &str,
        timeout: Duration,
    ) -> Result<RadioTransport, TransportError> {
        let ctx = self.ctx.clone();
        let u = uri.to_string();
        let conn = self
            .rt
            .block_on(async move { tokio::time::timeout(timeout, ctx.open_link(&u)).await })
            .map_err(|_| radio_err(uri, format!("no answer within {timeout:?}")))?
            .map_err(|e| radio_err(uri, e))?;
        let conn = Arc::new(conn);
        let (to_radio, mut to_rx) = tokio::sync::mpsc::channel::<crazyflie_link::Packet>(TO_RADIO);
        let (from_tx, from_radio): (SyncSender<_>, _) = sync_channel(FROM_RADIO);
        let closed = Arc::new(Mutex::new(None));
        let dropped = Arc::new(AtomicU64::new(0));
        let (c, cl) = (conn.clone(), closed.clone());
        self.rt.spawn(async move {
            while let Some(pk) = to_rx.recv().await {
                if let Err(e) = c.send_packet(pk).await {
                    *cl.lock().unwrap_or_else(|p| p.into_inner()) = Some(e.to_string());
                    break;
                }
            }
        });
        let (c, cl, dr) = (conn.clone(), closed.clone(), dropped.clone());
        self.rt.spawn(async move {
            loop {
                match c.recv_packet().await {
                    Ok(pk) => {
                        if from_tx.try_send(pk).is_err() {
                            dr.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    Err(e) => {
                        *cl.lock().unwrap_or_else(|p| p.into_inner()) = Some(e.to_string());
                        break;
                    }
                }
            }
        });
        Ok(RadioTransport {
            uri: uri.to_string(),
            to_radio,
            from_radio,
            closed,
            dropped,
            _hub: self.clone(),
            _conn: conn,
        })
    }
}

impl RadioTransport {
    /// Packets dropped because a queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    fn check_open(&self) -> Result<(), TransportError> {
        match self
            .closed
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .as_ref()
        {
            Some(reason) => Err(radio_err(&self.uri, format!("link closed: {reason}"))),
            None => Ok(()),
        }
    }
}

impl Transport for RadioTransport {
    fn send(&mut self, pk: &Packet) -> Result<(), TransportError> {
        self.check_open()?;
        let out = crazyflie_link::Packet::new(pk.port, pk.channel, pk.payload().to_vec());
        if self.to_radio.try_send(out).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        Ok(())
    }

    fn recv(&mut self) -> Result<Option<Received>, TransportError> {
        match self.from_radio.try_recv() {
            Ok(pk) => Ok(Some(
                match Packet::new(pk.get_port(), pk.get_channel(), pk.get_data()) {
                    Some(p) => Received::Packet(p),
                    None => Received::Garbage(DecodeError::TooLong(pk.get_data().len() + 1)),
                },
            )),
            Err(TryRecvError::Empty) => self.check_open().map(|_| None),
            Err(TryRecvError::Disconnected) => Err(radio_err(&self.uri, "the radio side stopped")),
        }
    }

    fn peer(&self) -> &str {
        &self.uri
    }
}
