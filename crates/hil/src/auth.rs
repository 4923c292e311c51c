//! The on-car protocol's seal: each car's own key ([`leaseway_seal`]), from a file on the
//! PC (`leaseway agent --car-key`) and on the car (`hil/qcar_agent.py --key-file`).

pub use leaseway_seal::{Key as CarKey, KeyError, Unsealed, MIN_KEY_BYTES};
