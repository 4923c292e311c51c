//! The lease table and environment pool in a store: etcd (a real cluster, guarded
//! transactions, watches) or in memory, with the same semantics.
#![deny(missing_docs)]

pub mod beacon;
mod cluster;
mod etcd;
pub mod grant;
mod json;
mod kv;
mod leftovers;
mod memory;
pub mod quarantine;
mod table;
mod watch;

pub use beacon::Beacon;
pub use cluster::EtcdCluster;
pub use etcd::{
    etcd_binary, shared_runtime, Access, Credentials, EtcdKv, EtcdServer, ServerTls, Tls,
};
pub use kv::{Guard, KeyValue, Kv, Outages, WatchEvent};
pub use leftovers::{leftovers, Leftovers, LeftoversError};
pub use memory::MemoryKv;
pub use quarantine::{Screen, StoreFault};
pub use table::{
    BlockDoc, ClockDoc, CommitOutcome, Layout, LeaseStore, OpCounts, SurroundingObject, TrafficDoc,
    TrafficObject, VehicleState, MAX_TXN_OPS,
};
pub use watch::{Mirror, TableWatch};

/// What can go wrong talking to a store.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The store cannot be reached (after retries with backoff).
    #[error("store unavailable at {endpoint}: {why}")]
    Unavailable {
        /// Where.
        endpoint: String,
        /// Why.
        why: String,
    },
    /// A value under the lease prefix does not decode.
    #[error("cannot decode `{key}`: {why}")]
    Decode {
        /// The key.
        key: String,
        /// Why.
        why: String,
    },
    /// etcd refused the request itself (authentication, permission): no retry helps.
    #[error("etcd at {endpoint} refused: {why} (an etcd with authentication on wants --etcd-user and --etcd-password-file; one over TLS --etcd-cacert, and with client certificates --etcd-cert and --etcd-key)")]
    Refused {
        /// Where.
        endpoint: String,
        /// Why.
        why: String,
    },
    /// Every attempt lost a race.
    #[error("lease table contended: gave up after {attempts} attempts")]
    Contended {
        /// How many.
        attempts: u32,
    },
}
