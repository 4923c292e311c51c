//! Shared set-up: every case runs against the in-memory store and a real etcd that the
//! test starts itself (fails loudly if etcd is not installed: run scripts/setup.sh).

use leaseway_store::*;
use std::sync::Arc;

pub struct Backend {
    pub name: &'static str,
    pub kv: Arc<dyn Kv>,
    _server: Option<EtcdServer>,
}

pub fn backends() -> Vec<Backend> {
    let server =
        EtcdServer::start().expect("etcd must be installed for the store tests (scripts/setup.sh)");
    let rt = shared_runtime().unwrap();
    let etcd =
        EtcdKv::connect(rt, std::slice::from_ref(&server.client_url)).expect("connect to our etcd");
    vec![
        Backend {
            name: "memory",
            kv: Arc::new(MemoryKv::new()),
            _server: None,
        },
        Backend {
            name: "etcd",
            kv: Arc::new(etcd),
            _server: Some(server),
        },
    ]
}
