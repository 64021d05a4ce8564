//! echelon over a real network:
//!
//! - [`wire`]: one UAV's state as it travels, a fixed little-endian layout with a version, a
//!   per-sender sequence number and an ed25519 signature (decodable from Python with `struct`);
//! - [`roster`]: the swarm's public keys (written by `echelon swarm` into the run directory),
//!   each agent's signing key, and the [`roster::Guard`] every receiver passes messages through:
//!   it drops unsigned, malformed, unknown-key, badly signed and replayed messages and counts
//!   each kind.
//!
//! - [`transport`] (feature `zenoh`): zenoh sessions (the launcher a router and the agents its
//!   clients, or a full mesh of peers), the swarm's key expressions, and liveliness tokens for
//!   detecting a dead process.
//!
//! - [`agent`] (feature `zenoh`): the `echelon-agent` processes, one per member and the
//!   observer, each running its replica of the simulator's mission;
//! - [`launch`] (feature `zenoh`): `echelon swarm`, which starts them, keeps the swarm's time
//!   and makes the faults real; [`summary`] (feature `zenoh`): its `network.json`;
//! - [`rundir`]: what these processes share through the run directory.

#[cfg(feature = "zenoh")]
pub mod agent;
#[cfg(feature = "zenoh")]
pub mod launch;
pub mod roster;
pub mod rundir;
#[cfg(feature = "zenoh")]
pub mod summary;
#[cfg(feature = "zenoh")]
pub mod transport;
#[cfg(feature = "zenoh")]
mod watch;
pub mod wire;
