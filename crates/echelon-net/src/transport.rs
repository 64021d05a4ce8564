//! The swarm's network: zenoh over TCP on the endpoints given (multicast scouting off: it is not
//! available everywhere, loopback in a sandbox included). Either the launcher is a router and
//! every agent its client ([`Topology::Router`]), or everyone is a peer and gossip makes a full
//! mesh ([`Topology::Mesh`]).
//!
//! Key expressions, under the run's name:
//! - `echelon/<run>/state/<uav>`: each agent's signed [`crate::wire`] messages;
//! - `echelon/<run>/alive/<uav>`: each agent's liveliness token, gone when its process dies
//!   (after the transport lease) or is stopped;
//! - `echelon/<run>/tick`: the clock's signed ticks.

use std::time::Duration;

use zenoh::Wait;
use zenoh::bytes::ZBytes;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;

/// A zenoh failure, with zenoh's message.
#[derive(Debug, thiserror::Error)]
#[error("zenoh: {0}")]
pub struct Error(String);

impl From<zenoh::Error> for Error {
    fn from(e: zenoh::Error) -> Error {
        Error(e.to_string())
    }
}

/// A peer's configuration: listen on `listen`, connect to `connect`, no multicast scouting,
/// and a transport lease of `lease` (how soon a dead peer's liveliness tokens go).
pub fn peer_config(
    listen: &[String],
    connect: &[String],
    lease: Duration,
) -> Result<zenoh::Config, Error> {
    config("peer", listen, connect, lease)
}

/// A router's configuration: listen on `listen` and route between the sessions that connect.
pub fn router_config(listen: &[String], lease: Duration) -> Result<zenoh::Config, Error> {
    config("router", listen, &[], lease)
}

/// A client's configuration: one session, to the router at `connect`; nothing listens.
pub fn client_config(connect: &[String], lease: Duration) -> Result<zenoh::Config, Error> {
    config("client", &[], connect, lease)
}

fn config(
    mode: &str,
    listen: &[String],
    connect: &[String],
    lease: Duration,
) -> Result<zenoh::Config, Error> {
    let list = |v: &[String]| {
        let quoted: Vec<String> = v.iter().map(|e| format!("\"{e}\"")).collect();
        format!("[{}]", quoted.join(","))
    };
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", &format!("\"{mode}\""))?;
    c.insert_json5("listen/endpoints", &list(listen))?;
    c.insert_json5("connect/endpoints", &list(connect))?;
    c.insert_json5("scouting/multicast/enabled", "false")?;
    c.insert_json5("transport/link/tx/lease", &lease.as_millis().to_string())?;
    Ok(c)
}

/// One process's place in the swarm's network.
pub struct Link {
    session: zenoh::Session,
    run: String,
}

/// Whether a UAV's liveliness token appeared or went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Liveliness {
    Alive(u32),
    Gone(u32),
}

impl Link {
    pub fn open(run: &str, config: zenoh::Config) -> Result<Link, Error> {
        Ok(Link {
            session: zenoh::open(config).wait().map_err(Error::from)?,
            run: run.to_string(),
        })
    }

    fn key(&self, what: &str, uav: u32) -> String {
        format!("echelon/{}/{what}/{uav}", self.run)
    }

    /// Messages are never dropped under congestion (the sender waits), so a lock-step swarm
    /// loses none. `express`: sent at once, not batched with others on the link.
    fn publisher(&self, key: String, express: bool) -> Result<Publisher<'static>, Error> {
        self.session
            .declare_publisher(key)
            .congestion_control(CongestionControl::Block)
            .express(express)
            .wait()
            .map_err(Error::from)
    }

    /// Where UAV `uav` sends its states: to the clock and the observer (the members hear them
    /// in the clock's ticks, and each other's directly only until the first). They are
    /// batched, each queued for at most zenoh's batching time limit.
    pub fn state_publisher(&self, uav: u32) -> Result<Publisher<'static>, Error> {
        self.publisher(self.key("state", uav), false)
    }

    /// Where the clock sends its ticks.
    pub fn tick_publisher(&self) -> Result<Publisher<'static>, Error> {
        // Express: a tick is one small message a step that every process waits for.
        self.publisher(format!("echelon/{}/tick", self.run), true)
    }

    /// Calls `f` with the payload of every message on the tick key, from anyone.
    pub fn on_ticks(
        &self,
        f: impl Fn(Vec<u8>) + Send + Sync + 'static,
    ) -> Result<Subscriber<()>, Error> {
        self.subscribe(format!("echelon/{}/tick", self.run), f)
    }

    /// Calls `f` with the payload of every message on `key`.
    fn subscribe(
        &self,
        key: String,
        f: impl Fn(Vec<u8>) + Send + Sync + 'static,
    ) -> Result<Subscriber<()>, Error> {
        self.session
            .declare_subscriber(key)
            .callback(move |sample| f(sample.payload().to_bytes().into_owned()))
            .wait()
            .map_err(Error::from)
    }

    /// Sends one message on a publisher.
    pub fn send(publisher: &Publisher<'_>, message: &[u8]) -> Result<(), Error> {
        publisher
            .put(ZBytes::from(message.to_vec()))
            .wait()
            .map_err(Error::from)
    }

    /// Calls `f` with the payload of every state message of the run, from any sender (the
    /// receiver's [`crate::roster::Guard`] decides what to believe).
    pub fn on_states(
        &self,
        f: impl Fn(Vec<u8>) + Send + Sync + 'static,
    ) -> Result<Subscriber<()>, Error> {
        self.subscribe(format!("echelon/{}/state/*", self.run), f)
    }

    /// Announces UAV `uav` alive for as long as the token (and the process) lives.
    pub fn alive(&self, uav: u32) -> Result<LivelinessToken, Error> {
        self.token("alive", uav)
    }

    /// Calls `f` when a UAV's token appears (including those alive already) or goes.
    pub fn on_liveliness(
        &self,
        f: impl Fn(Liveliness) + Send + Sync + 'static,
    ) -> Result<Subscriber<()>, Error> {
        self.on_tokens("alive", f)
    }

    /// A liveliness token `echelon/<run>/<what>/<uav>`, for as long as it lives (`ready`: the
    /// process has heard everyone, so the mesh is complete).
    pub fn token(&self, what: &str, uav: u32) -> Result<LivelinessToken, Error> {
        self.session
            .liveliness()
            .declare_token(self.key(what, uav))
            .wait()
            .map_err(Error::from)
    }

    /// Calls `f` when a token `echelon/<run>/<what>/<uav>` appears (including those there
    /// already) or goes.
    pub fn on_tokens(
        &self,
        what: &str,
        f: impl Fn(Liveliness) + Send + Sync + 'static,
    ) -> Result<Subscriber<()>, Error> {
        let prefix = format!("echelon/{}/{what}/", self.run);
        self.session
            .liveliness()
            .declare_subscriber(format!("{prefix}*"))
            .history(true)
            .callback(move |sample| {
                let Some(uav) = sample
                    .key_expr()
                    .as_str()
                    .strip_prefix(&prefix)
                    .and_then(|u| u.parse().ok())
                else {
                    return;
                };
                f(match sample.kind() {
                    SampleKind::Put => Liveliness::Alive(uav),
                    SampleKind::Delete => Liveliness::Gone(uav),
                })
            })
            .wait()
            .map_err(Error::from)
    }

    pub fn close(self) -> Result<(), Error> {
        self.session.close().wait().map_err(Error::from)
    }
}
