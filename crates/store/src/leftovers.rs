//! What a run does with the keys an earlier run left under its prefix (a store leaseway
//! did not start: `--etcd`). Another run's leases would be this run's too.

use crate::{Kv, StoreError, MAX_TXN_OPS};

/// What to do with an earlier run's keys.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Leftovers {
    /// Stop with an error that says so (the default).
    Refuse,
    /// Delete them first.
    Clear,
    /// Run on them as they are.
    Keep,
}

/// Why a run cannot start on its prefix.
#[derive(Debug, thiserror::Error)]
pub enum LeftoversError {
    /// The prefix holds an earlier run's keys and the run was told to refuse them.
    #[error("the store holds {keys} keys of an earlier run under {prefix}/ (its leases would be this run's): pass --fresh to delete them, --reuse to run on them, or another --prefix")]
    Found {
        /// The prefix.
        prefix: String,
        /// How many keys.
        keys: usize,
    },
    /// The store failed.
    #[error("{0}")]
    Store(#[from] StoreError),
}

/// Applies `what` to the keys under `prefix`.
pub fn leftovers(kv: &dyn Kv, prefix: &str, what: Leftovers) -> Result<(), LeftoversError> {
    if what == Leftovers::Keep {
        return Ok(());
    }
    let (kvs, _) = kv.get_prefix(&format!("{prefix}/"))?;
    if kvs.is_empty() {
        return Ok(());
    }
    if what == Leftovers::Refuse {
        return Err(LeftoversError::Found {
            prefix: prefix.to_string(),
            keys: kvs.len(),
        });
    }
    let keys: Vec<String> = kvs.into_iter().map(|k| k.key).collect();
    for chunk in keys.chunks(MAX_TXN_OPS) {
        kv.txn_with_deletes(&[], &[], chunk)?;
    }
    Ok(())
}
