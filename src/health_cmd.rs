//! `atoc health`: is a service live? Exits 0 when the liveliness token `alive/<role>/<id>`
//! of the world is declared (the service is up and reachable through the zenoh network), 1
//! with a message on stderr when it is not, or when nothing answered; always within
//! `--timeout-s`. It is the healthcheck of every service of `deploy/compose.yaml`, run in the
//! service's own container (exec form: the images have no shell).

use std::sync::mpsc::RecvTimeoutError;
use std::time::Duration;

use anyhow::{Context, bail};
use atoc_bus::{Bus, ZenohArgs};
use atoc_protocol::{DEFAULT_WORLD, Id, Keys, Role, WireFormat};
use clap::Args;
use clap::builder::{PossibleValuesParser, TypedValueParser};
use tokio::time::Instant;

#[derive(Args, Debug)]
pub struct HealthArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// World the service joined.
    #[arg(long, env = "ATOC_WORLD", default_value = DEFAULT_WORLD)]
    pub world: String,
    /// The service's role.
    #[arg(long, value_parser = role_parser())]
    pub role: Role,
    /// The service's id: the robot (agent), the node (compute-node), the world (world-sim),
    /// the router's `--id` (router, default `router0`).
    #[arg(long)]
    pub id: String,
    /// Give up (exit 1) after this many seconds, session opening included.
    #[arg(long, default_value_t = 2.0)]
    pub timeout_s: f64,
}

/// `agent | compute-node | world-sim | router`, listed in `--help`.
fn role_parser() -> impl TypedValueParser<Value = Role> {
    PossibleValuesParser::new(Role::ALL.map(Role::as_str))
        .map(|s| s.parse::<Role>().expect("one of Role::ALL"))
}

/// Longest `--timeout-s` accepted (a healthcheck, not a wait).
const MAX_TIMEOUT_S: f64 = 3600.0;

/// Time kept back from the liveliness query so that its answer arrives within the timeout.
const ANSWER_MARGIN: Duration = Duration::from_millis(150);

/// What the checking thread reports.
enum Step {
    Answer(anyhow::Result<bool>),
    Closed,
}

pub fn run(args: HealthArgs) -> anyhow::Result<()> {
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0 && args.timeout_s <= MAX_TIMEOUT_S) {
        bail!(
            "--timeout-s must be in (0, {MAX_TIMEOUT_S}], got {}",
            args.timeout_s
        );
    }
    let timeout = Duration::from_secs_f64(args.timeout_s);
    let start = std::time::Instant::now();
    let id = Id::new(args.id.clone()).context("--id")?;
    let keys = Keys::new(&args.world).context("--world")?;
    let token = keys.alive(args.role, &id);
    let what = format!("{} {id} on world {}", args.role, args.world);

    // Opening a zenoh session blocks its thread (a client retries an absent router): the
    // check runs on a thread of its own, and this one stops waiting at the timeout.
    let (tx, rx) = std::sync::mpsc::channel();
    let (zenoh, role) = (args.zenoh.clone(), args.role);
    std::thread::Builder::new()
        .name("health".into())
        .spawn(move || check(&zenoh, keys, role, &id, timeout, &tx))
        .context("starting the check")?;
    let left = |start: std::time::Instant| timeout.saturating_sub(start.elapsed());
    let answer = match rx.recv_timeout(left(start)) {
        Ok(Step::Answer(a)) => a,
        Ok(Step::Closed) | Err(RecvTimeoutError::Disconnected) => {
            bail!("{what}: the check stopped without an answer")
        }
        Err(RecvTimeoutError::Timeout) => bail!(
            "{what}: no answer within {} s (is the router reachable? --connect {:?})",
            args.timeout_s,
            args.zenoh.connect
        ),
    };
    // Leave the router a closed session rather than a dropped connection, time permitting.
    let _ = rx.recv_timeout(left(start));
    match answer {
        Ok(true) => {
            println!("{what}: live");
            Ok(())
        }
        Ok(false) => bail!(
            "{what}: not live (no liveliness token {token} within {} s)",
            args.timeout_s
        ),
        Err(e) => Err(e.context(format!("{what}: health check failed"))),
    }
}

/// Opens a session, asks for the role's tokens until shortly before the timeout, reports the
/// answer, closes the session.
fn check(
    zenoh: &ZenohArgs,
    keys: Keys,
    role: Role,
    id: &Id,
    timeout: Duration,
    tx: &std::sync::mpsc::Sender<Step>,
) {
    let deadline = Instant::now() + timeout;
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            let _ = tx.send(Step::Answer(Err(
                anyhow::Error::from(e).context("starting the tokio runtime")
            )));
            return;
        }
    };
    rt.block_on(async {
        let session = match open(zenoh, timeout).await {
            Ok(s) => s,
            Err(e) => {
                let _ = tx.send(Step::Answer(Err(e)));
                return;
            }
        };
        let bus = Bus::new(session, keys, WireFormat::Postcard);
        let wait = deadline
            .saturating_duration_since(Instant::now())
            .saturating_sub(ANSWER_MARGIN)
            .max(Duration::from_millis(1));
        let answer = bus
            .live(role, wait)
            .await
            .map(|live| live.iter().any(|l| l == id))
            .context("liveliness query");
        let _ = tx.send(Step::Answer(answer));
        let _ = bus.session().close().await;
        let _ = tx.send(Step::Closed);
    });
}

/// The session `zenoh` describes, its connection attempts bounded by `timeout` (a client
/// session otherwise retries forever).
async fn open(zenoh: &ZenohArgs, timeout: Duration) -> anyhow::Result<zenoh::Session> {
    let mut cfg = zenoh.to_zenoh_config().context("zenoh configuration")?;
    cfg.insert_json5("connect/timeout_ms", &timeout.as_millis().to_string())
        .map_err(|e| anyhow::anyhow!("connect/timeout_ms: {e}"))?;
    atoc_bus::open(cfg)
        .await
        .context("opening the zenoh session")
}
