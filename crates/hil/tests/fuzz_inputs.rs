//! What comes from outside the agent (the car's datagrams, its HTTP answers) never makes
//! it panic: any bytes decode to a message or to a refusal that says why.

use leaseway_hil::protocol::{decode, encode, Message};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn any_bytes_decode_or_are_refused(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        match decode(&bytes) {
            // (What it accepted it can send again: floats may move in their last bit.)
            Ok(m) => prop_assert!(decode(&encode(&m)).is_ok()),
            Err(why) => prop_assert!(!why.to_string().is_empty()),
        }
    }

    #[test]
    fn json_with_any_fields_decodes_or_is_refused(
        v in 0u64..4,
        kind in prop_oneof!["poll", "state", "command", "error", "teleport", ""],
        seq in any::<i64>(),
        x in any::<f64>(),
    ) {
        let text = format!(r#"{{"v":{v},"type":"{kind}","seq":{seq},"session":{seq},"speed":{x:?},"t_agent":{x:?},"pos":[{x:?},{x:?}]}}"#);
        if let Ok(m) = decode(text.as_bytes()) {
            prop_assert!(decode(&encode(&m)).is_ok());
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// A datagram from anyone: opened only under the key it was sealed with, never a panic.
    #[test]
    fn any_datagram_opens_only_under_its_key(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let key = leaseway_hil::auth::CarKey::new(vec![5; 32]).unwrap();
        prop_assert!(key.open(&bytes).is_err());
        let sealed = key.seal(&bytes);
        prop_assert_eq!(key.open(&sealed).unwrap(), &bytes[..]);
    }
}

#[test]
fn a_round_trip_of_a_known_message() {
    let m = decode(&encode(&Message::Error {
        echo: 3,
        why: "x".into(),
    }))
    .unwrap();
    assert!(matches!(m, Message::Error { echo: 3, .. }));
}
