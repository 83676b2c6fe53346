//! Command-line arguments flattened into every binary, with environment overrides so that
//! compose files can configure services without rewriting commands.

use std::path::PathBuf;

use atoc_protocol::{DEFAULT_WORLD, WireFormat};
use clap::{Args, ValueEnum};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ZenohMode {
    Peer,
    Client,
    Router,
}

impl ZenohMode {
    pub fn as_str(self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
            ZenohMode::Router => "router",
        }
    }
}

/// Zenoh settings of a service.
#[derive(Debug, Clone, Default, Args)]
pub struct ZenohArgs {
    /// A zenoh configuration file (JSON5); the options below override it.
    #[arg(long, env = "ATOC_ZENOH_CONFIG")]
    pub zenoh_config: Option<PathBuf>,
    /// Zenoh mode (deployments: clients connected to one router).
    #[arg(long, env = "ATOC_MODE", value_enum)]
    pub mode: Option<ZenohMode>,
    /// Endpoints to connect to, e.g. tcp/127.0.0.1:7447 (comma-separated in the env var).
    #[arg(long, env = "ATOC_CONNECT", value_delimiter = ',')]
    pub connect: Vec<String>,
    /// Endpoints to listen on, e.g. tcp/0.0.0.0:7447 (comma-separated in the env var).
    #[arg(long, env = "ATOC_LISTEN", value_delimiter = ',')]
    pub listen: Vec<String>,
    /// Enable multicast scouting (off by default: it does not cross hosts or Docker networks).
    #[arg(long, env = "ATOC_MULTICAST_SCOUTING")]
    pub multicast_scouting: bool,
    /// Any other zenoh setting, as KEY=JSON5 (e.g. `transport/unicast/lowlatency=true`).
    #[arg(long = "zenoh-set", value_name = "KEY=JSON5")]
    pub set: Vec<String>,
    /// Mutual TLS: the certificate authority every peer's certificate must be signed by (PEM;
    /// `atoc certs` makes one). With it, only `tls/` links are used, and this service shows
    /// `--tls-cert` to its peers and requires theirs (docs/security.md).
    #[arg(long, env = "ATOC_TLS_CA", requires_all = ["tls_cert", "tls_key"])]
    pub tls_ca: Option<PathBuf>,
    /// This service's certificate (PEM), signed by `--tls-ca`; its common name is the
    /// subject of the router's access control (`agent.ugv0`, `world-sim`, ...).
    #[arg(long, env = "ATOC_TLS_CERT", requires = "tls_ca")]
    pub tls_cert: Option<PathBuf>,
    /// The private key of `--tls-cert` (PEM, PKCS#8).
    #[arg(long, env = "ATOC_TLS_KEY", requires = "tls_ca")]
    pub tls_key: Option<PathBuf>,
    /// No default listener (in-process sessions); explicit `listen` endpoints still apply.
    #[arg(skip)]
    pub isolated: bool,
}

/// What every service binary takes: its configuration file, the zenoh connection, the world
/// and the payload format.
#[derive(Debug, Clone, Args)]
pub struct ServiceArgs {
    /// The service's configuration (TOML; examples in deploy/config/). Defaults without it.
    #[arg(long, env = "ATOC_CONFIG")]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// World id: every key is under `atoc/<world>/` [default: the configuration's, else
    /// `default`].
    #[arg(long, env = "ATOC_WORLD")]
    pub world: Option<String>,
    /// Payload format of what this service publishes (it reads both).
    #[arg(long, env = "ATOC_FORMAT", default_value = "postcard")]
    pub format: WireFormat,
}

impl ServiceArgs {
    /// The world these arguments name, else `configured` (a service's config may name one),
    /// else [`DEFAULT_WORLD`].
    pub fn world_or(&self, configured: Option<&str>) -> String {
        self.world
            .as_deref()
            .or(configured)
            .unwrap_or(DEFAULT_WORLD)
            .to_string()
    }

    /// The world: `--world`, else the one `[system]` of the configuration names (the
    /// built-in system file without `--config`), else [`DEFAULT_WORLD`]. An unreadable file
    /// counts as naming none (loading the configuration reports it).
    pub fn resolved_world(&self) -> String {
        let text = match self.config.as_deref() {
            Some(p) => std::fs::read_to_string(p).ok(),
            None => Some(crate::system::SYSTEM_TOML.to_string()),
        };
        let named = text
            .and_then(|t| toml::from_str::<toml::Table>(&t).ok())
            .and_then(|t| crate::system::world_id(&t));
        self.world_or(named.as_deref())
    }

    /// The service `name`'s configuration and the world `[system]` names: from `--config` (a
    /// system file or the service's own), else the built-in system file
    /// ([`crate::system`]).
    pub fn load_service_config<T: serde::de::DeserializeOwned>(
        &self,
        name: &str,
        shares: &[crate::system::Share],
    ) -> Result<(T, Option<String>), crate::ConfigFileError> {
        crate::system::load_service(self.config.as_deref(), name, shares)
    }
}
