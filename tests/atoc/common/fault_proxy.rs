//! A user-space TCP fault proxy (this kernel has no netem): it listens on a loopback port and
//! forwards every accepted connection to an upstream address, both directions, with faults
//! set at run time through a [`FaultHandle`]:
//!
//! - **delay**: an added one-way delay per chunk, `mean ± uniform jitter`, keeping the order
//!   within a direction: a chunk read at `arrival` is written at
//!   `max(arrival + sample, release of the previous chunk)`;
//! - **stall**: every byte is held (still read, queued) until the stall is lifted;
//! - **cut**: every current connection is closed at once, and new ones are refused (accepted
//!   and closed) for a while if asked.
//!
//! The jitter comes from a seeded xorshift generator (the `atoc` crate's tests have no `rand`),
//! so a seed gives the same delay sequence.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{mpsc, watch};
use tokio::time::Instant;

/// Longest wait for the upstream connection of an accepted client.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// xorshift64*: small, seeded, good enough for jitter.
#[derive(Debug, Clone)]
struct XorShift(u64);

impl XorShift {
    fn new(seed: u64) -> Self {
        // A zero state stays zero: mix the seed into a non-zero one.
        Self((seed ^ 0x9E37_79B9_7F4A_7C15) | 1)
    }
    fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [−1, 1].
    fn symmetric(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

#[derive(Debug)]
struct Delay {
    mean: Duration,
    jitter: Duration,
    rng: XorShift,
}

impl Delay {
    fn sample(&mut self) -> Duration {
        if self.jitter.is_zero() {
            return self.mean;
        }
        let d = self.mean.as_secs_f64() + self.jitter.as_secs_f64() * self.rng.symmetric();
        Duration::from_secs_f64(d.max(0.0))
    }
}

/// What the proxy counted.
#[derive(Debug, Default)]
pub struct ProxyStats {
    pub accepted: AtomicU64,
    pub refused: AtomicU64,
    pub cuts: AtomicU64,
    /// Bytes written towards the upstream / towards the clients.
    pub bytes_up: AtomicU64,
    pub bytes_down: AtomicU64,
    pub chunks: AtomicU64,
}

struct Shared {
    upstream: SocketAddr,
    delay: Mutex<Delay>,
    refuse_until: Mutex<Option<Instant>>,
    stalled: watch::Sender<bool>,
    /// Bumped by every cut: connections accepted before close.
    cut_gen: watch::Sender<u64>,
    /// Raised when the proxy is dropped: everything ends.
    closed: watch::Sender<bool>,
    stats: ProxyStats,
}

/// Sets the faults of a running proxy; cheap to clone.
#[derive(Clone)]
pub struct FaultHandle(Arc<Shared>);

impl FaultHandle {
    /// Added one-way delay per chunk, `mean ± jitter` (uniform), both directions.
    pub fn set_delay(&self, mean: Duration, jitter: Duration) {
        let mut d = self.0.delay.lock().unwrap();
        d.mean = mean;
        d.jitter = jitter.min(mean);
    }
    /// Hold every byte (both directions) until [`FaultHandle::release`].
    pub fn stall(&self) {
        self.0.stalled.send_replace(true);
    }
    /// Lift a stall: what was held goes out in order.
    pub fn release(&self) {
        self.0.stalled.send_replace(false);
    }
    /// Close every current connection; refuse new ones for `refuse_for` (zero: none refused).
    pub fn cut(&self, refuse_for: Duration) {
        *self.0.refuse_until.lock().unwrap() = Some(Instant::now() + refuse_for);
        self.0.stats.cuts.fetch_add(1, Ordering::Relaxed);
        self.0.cut_gen.send_modify(|g| *g += 1);
    }
    pub fn stats(&self) -> &ProxyStats {
        &self.0.stats
    }
    fn sample_delay(&self) -> Duration {
        self.0.delay.lock().unwrap().sample()
    }
    fn refusing(&self) -> bool {
        self.0
            .refuse_until
            .lock()
            .unwrap()
            .is_some_and(|t| Instant::now() < t)
    }
}

/// The proxy: runs on the tokio runtime it was started on until dropped (then every
/// connection is closed).
pub struct FaultProxy {
    addr: SocketAddr,
    handle: FaultHandle,
    accept: tokio::task::JoinHandle<()>,
}

impl FaultProxy {
    /// Listens on `127.0.0.1:<ephemeral>` and forwards to `upstream`; no faults until set.
    pub async fn start(upstream: SocketAddr, seed: u64) -> std::io::Result<Self> {
        let listener = TcpListener::bind("127.0.0.1:0").await?;
        let addr = listener.local_addr()?;
        let shared = Arc::new(Shared {
            upstream,
            delay: Mutex::new(Delay {
                mean: Duration::ZERO,
                jitter: Duration::ZERO,
                rng: XorShift::new(seed),
            }),
            refuse_until: Mutex::new(None),
            stalled: watch::channel(false).0,
            cut_gen: watch::channel(0).0,
            closed: watch::channel(false).0,
            stats: ProxyStats::default(),
        });
        let handle = FaultHandle(shared);
        let accept = tokio::spawn(accept_loop(listener, handle.clone()));
        Ok(Self {
            addr,
            handle,
            accept,
        })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The zenoh endpoint of the proxy, `tcp/127.0.0.1:PORT`.
    pub fn endpoint(&self) -> String {
        format!("tcp/{}", self.addr)
    }

    pub fn handle(&self) -> FaultHandle {
        self.handle.clone()
    }
}

impl Drop for FaultProxy {
    fn drop(&mut self) {
        self.accept.abort();
        self.handle.0.closed.send_replace(true);
    }
}

/// Resolves once the flag is `value` (or its sender is gone).
async fn until(rx: &mut watch::Receiver<bool>, value: bool) {
    let _ = rx.wait_for(|v| *v == value).await.is_ok();
}

async fn accept_loop(listener: TcpListener, h: FaultHandle) {
    let mut closed = h.0.closed.subscribe();
    loop {
        let (client, _) = tokio::select! {
            r = listener.accept() => match r {
                Ok(c) => c,
                Err(e) => {
                    tracing::warn!(error = %e, "fault proxy: accept");
                    tokio::time::sleep(Duration::from_millis(10)).await;
                    continue;
                }
            },
            () = until(&mut closed, true) => return,
        };
        if h.refusing() {
            h.0.stats.refused.fetch_add(1, Ordering::Relaxed);
            drop(client);
            continue;
        }
        h.0.stats.accepted.fetch_add(1, Ordering::Relaxed);
        tokio::spawn(connection(client, h.clone()));
    }
}

/// One client: connect upstream, pipe both ways until either side closes, a cut, or the
/// proxy's end.
async fn connection(client: TcpStream, h: FaultHandle) {
    // A new receiver has seen the current generation: only a later cut wakes it.
    let mut cut = h.0.cut_gen.subscribe();
    let mut closed = h.0.closed.subscribe();
    let upstream =
        match tokio::time::timeout(CONNECT_TIMEOUT, TcpStream::connect(h.0.upstream)).await {
            Ok(Ok(s)) => s,
            _ => return,
        };
    let _ = client.set_nodelay(true);
    let _ = upstream.set_nodelay(true);
    let (c_rd, c_wr) = client.into_split();
    let (u_rd, u_wr) = upstream.into_split();
    let both = async {
        tokio::try_join!(
            pipe(c_rd, u_wr, h.clone(), true),
            pipe(u_rd, c_wr, h.clone(), false)
        )
    };
    tokio::select! {
        _ = both => {}
        _ = cut.changed() => {}
        () = until(&mut closed, true) => {}
    }
    // Dropping the halves closes both sockets.
}

/// One direction: a reader stamping each chunk with its release time, a writer holding it
/// until then (and while stalled). Ends when the reader's side closes and all is written, or
/// on the first error.
async fn pipe(
    mut rd: OwnedReadHalf,
    mut wr: OwnedWriteHalf,
    h: FaultHandle,
    up: bool,
) -> std::io::Result<()> {
    let (tx, mut rx) = mpsc::unbounded_channel::<(Instant, Vec<u8>)>();
    let reader = {
        let h = h.clone();
        async move {
            let mut buf = vec![0u8; 64 * 1024];
            let mut last = Instant::now();
            loop {
                let n = rd.read(&mut buf).await?;
                if n == 0 {
                    return Ok::<(), std::io::Error>(());
                }
                let release = (Instant::now() + h.sample_delay()).max(last);
                last = release;
                if tx.send((release, buf[..n].to_vec())).is_err() {
                    return Ok(());
                }
            }
        }
    };
    let writer = async move {
        let mut stalled = h.0.stalled.subscribe();
        while let Some((release, bytes)) = rx.recv().await {
            loop {
                until(&mut stalled, false).await;
                tokio::time::sleep_until(release).await;
                if !*stalled.borrow() {
                    break;
                }
            }
            wr.write_all(&bytes).await?;
            let counter = if up {
                &h.0.stats.bytes_up
            } else {
                &h.0.stats.bytes_down
            };
            counter.fetch_add(bytes.len() as u64, Ordering::Relaxed);
            h.0.stats.chunks.fetch_add(1, Ordering::Relaxed);
        }
        wr.shutdown().await
    };
    tokio::try_join!(reader, writer).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::XorShift;

    #[test]
    fn xorshift_is_seeded_and_uniform() {
        let (mut a, mut b) = (XorShift::new(7), XorShift::new(7));
        let xs: Vec<f64> = (0..10_000).map(|_| a.symmetric()).collect();
        assert!(xs.iter().all(|&x| x == b.symmetric()));
        assert!(xs.iter().all(|x| (-1.0..=1.0).contains(x)));
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        assert!(mean.abs() < 0.05, "mean {mean}");
        assert!(xs.iter().any(|&x| x < -0.9) && xs.iter().any(|&x| x > 0.9));
    }
}
