//! The zenoh flags: a client's, `supervisor run`'s and the bridge's.

use super::*;

/// How a client reaches the bridges.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ZenohClient {
    /// A zenoh configuration file (JSON5) for this client; it decides everything
    /// (endpoints, scouting, TLS)
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// The endpoint of a bridge or router to connect to (repeatable; default
    /// tcp/127.0.0.1:7447)
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh_connect: Vec<String>,
}

/// `supervisor run`'s zenoh flags.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ZenohRun {
    /// Start the zenoh bridge: the run's telemetry, roster, events and a decimated state
    /// stream under edrm/<host>/<run>/…, and `status`/`swap` queries (see
    /// `supervisor status --zenoh`). Listens on tcp/127.0.0.1:7447 only unless told
    #[arg(long)]
    pub zenoh: bool,
    /// The bridge's zenoh configuration file (JSON5; it decides endpoints, scouting,
    /// routers, TLS, access control)
    #[arg(long, value_name = "FILE", requires = "zenoh")]
    pub zenoh_config: Option<PathBuf>,
    /// Where the bridge listens (repeatable; default tcp/127.0.0.1:7447)
    #[arg(long, value_name = "ENDPOINT", requires = "zenoh")]
    pub zenoh_listen: Vec<String>,
    /// A router or peer the bridge connects to (repeatable)
    #[arg(long, value_name = "ENDPOINT", requires = "zenoh")]
    pub zenoh_connect: Vec<String>,
    /// The host name in the keys (default: this machine's)
    #[arg(long, value_name = "NAME", requires = "zenoh")]
    pub zenoh_host: Option<String>,
    /// States per second on edrm/<host>/<run>/state (1–1000; default 50)
    #[arg(long, value_name = "HZ", requires = "zenoh")]
    pub zenoh_state_hz: Option<f64>,
    /// Let remote clients swap controllers (off by default); needs
    /// --zenoh-credential-file
    #[arg(long, requires = "zenoh_credential_file")]
    pub zenoh_allow_swap: bool,
    /// The credential a remote swap must carry: the file's first line (at least 16
    /// characters; keep it readable by the stack's user only)
    #[arg(long, value_name = "FILE", requires = "zenoh")]
    pub zenoh_credential_file: Option<PathBuf>,
}

/// The bridge's own arguments (`supervisor bridge`, started by `run --zenoh`).
#[derive(Debug, Clone, clap::Args)]
pub struct BridgeArgs {
    /// The run
    #[arg(long)]
    pub run_id: String,
    /// The run's configuration (its OUT/config.json, read when a client asks for it)
    #[arg(long)]
    pub config: PathBuf,
    #[command(flatten)]
    pub zenoh: ZenohRun,
}
