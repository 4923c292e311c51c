//! Sealed datagrams: HMAC-SHA256 under a key shared by the two ends and nobody else. The
//! on-car protocol seals with the car's own key (a file on the PC and on the car); the
//! intersection's clock with a key of the run's own, published beside its address in the
//! store.
//!
//! A sealed datagram is the message's JSON, a newline, and the 64 hex digits of the HMAC
//! of that JSON. A datagram without a valid seal is dropped unanswered (and counted): the
//! receiver neither acts on it nor tells its sender anything.
#![deny(missing_docs)]

use hmac::{Hmac, Mac};
use sha2::Sha256;
use std::path::Path;

/// The shortest key taken, bytes (HMAC-SHA256's own strength).
pub const MIN_KEY_BYTES: usize = 32;

/// A key. Its bytes are never printed (`Debug` shows only its length); serialized, it is
/// its hex text (for the documents that hand it to the other end).
#[derive(Clone)]
pub struct Key(Vec<u8>);

impl serde::Serialize for Key {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_hex())
    }
}

impl<'de> serde::Deserialize<'de> for Key {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Key, D::Error> {
        let text = String::deserialize(d)?;
        let bytes = from_hex(&text).map_err(serde::de::Error::custom)?;
        Key::new(bytes).map_err(serde::de::Error::custom)
    }
}

impl PartialEq for Key {
    fn eq(&self, other: &Key) -> bool {
        self.0 == other.0
    }
}

impl std::fmt::Debug for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Key({} bytes)", self.0.len())
    }
}

/// Why a key file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    /// It cannot be read.
    #[error("car key {path}: {why}")]
    Unreadable {
        /// The file.
        path: String,
        /// Why.
        why: String,
    },
    /// Its text is not a long enough key in hex.
    #[error("car key {path}: {why} (make one with `leaseway car-key FILE`)")]
    Malformed {
        /// The file.
        path: String,
        /// Why.
        why: String,
    },
}

/// Why a datagram was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Unsealed {
    /// It has no seal.
    #[error("not sealed")]
    NoSeal,
    /// Its seal does not match its message under this key.
    #[error("seal does not match")]
    BadSeal,
}

impl Key {
    /// A key from its bytes; at least [`MIN_KEY_BYTES`].
    pub fn new(bytes: Vec<u8>) -> Result<Key, String> {
        if bytes.len() < MIN_KEY_BYTES {
            return Err(format!(
                "{} bytes, at least {MIN_KEY_BYTES} needed",
                bytes.len()
            ));
        }
        Ok(Key(bytes))
    }

    /// A fresh random key (from the operating system's generator).
    pub fn generate() -> std::io::Result<Key> {
        use std::io::Read;
        let mut b = vec![0u8; MIN_KEY_BYTES];
        std::fs::File::open("/dev/urandom")?.read_exact(&mut b)?;
        Ok(Key(b))
    }

    /// Reads a key file: the key in hex, whitespace around it ignored.
    pub fn from_file(path: &Path) -> Result<Key, KeyError> {
        let text = std::fs::read_to_string(path).map_err(|e| KeyError::Unreadable {
            path: path.display().to_string(),
            why: e.to_string(),
        })?;
        let malformed = |why: String| KeyError::Malformed {
            path: path.display().to_string(),
            why,
        };
        let bytes = from_hex(text.trim()).map_err(malformed)?;
        Key::new(bytes).map_err(malformed)
    }

    /// The key as a key file holds it.
    pub fn to_hex(&self) -> String {
        to_hex(&self.0)
    }

    fn mac(&self, body: &[u8]) -> Hmac<Sha256> {
        let mut m = Hmac::<Sha256>::new_from_slice(&self.0).expect("HMAC takes any key length");
        m.update(body);
        m
    }

    /// `body` sealed: `body`, a newline, its HMAC in hex.
    pub fn seal(&self, body: &[u8]) -> Vec<u8> {
        let tag = self.mac(body).finalize().into_bytes();
        let mut out = Vec::with_capacity(body.len() + 65);
        out.extend_from_slice(body);
        out.push(b'\n');
        out.extend_from_slice(to_hex(&tag).as_bytes());
        out
    }

    /// The message of a sealed datagram, if its seal is this key's (compared in constant
    /// time).
    pub fn open<'a>(&self, datagram: &'a [u8]) -> Result<&'a [u8], Unsealed> {
        let at = datagram
            .iter()
            .rposition(|&b| b == b'\n')
            .ok_or(Unsealed::NoSeal)?;
        let (body, tag) = (&datagram[..at], &datagram[at + 1..]);
        let tag = std::str::from_utf8(tag)
            .ok()
            .and_then(|t| from_hex(t).ok())
            .ok_or(Unsealed::NoSeal)?;
        self.mac(body)
            .verify_slice(&tag)
            .map_err(|_| Unsealed::BadSeal)?;
        Ok(body)
    }
}

fn to_hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn from_hex(t: &str) -> Result<Vec<u8>, String> {
    if !t.len().is_multiple_of(2) {
        return Err("an odd number of hex digits".into());
    }
    (0..t.len())
        .step_by(2)
        .map(|i| {
            t.get(i..i + 2)
                .and_then(|d| u8::from_str_radix(d, 16).ok())
                .ok_or_else(|| "not hex".to_string())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(b: u8) -> Key {
        Key::new(vec![b; 32]).unwrap()
    }

    #[test]
    fn a_sealed_message_opens_under_its_key_only() {
        let body = br#"{"v":3,"type":"poll"}"#;
        let sealed = key(1).seal(body);
        assert_eq!(key(1).open(&sealed).unwrap(), body);
        assert_eq!(key(2).open(&sealed), Err(Unsealed::BadSeal));
        assert_eq!(key(1).open(body), Err(Unsealed::NoSeal));
        // One byte of the message changed: the seal no longer matches.
        let mut forged = sealed.clone();
        forged[5] ^= 1;
        assert_eq!(key(1).open(&forged), Err(Unsealed::BadSeal));
        // The HMAC is SHA-256's (RFC 4231 test case 2, key "Jefe").
        let jefe = Key(b"Jefe".to_vec());
        let s = jefe.seal(b"what do ya want for nothing?");
        assert!(s.ends_with(b"5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843"));
    }

    #[test]
    fn key_files_are_hex_of_at_least_32_bytes_and_never_printed() {
        let d = std::env::temp_dir().join(format!("leaseway-key-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let good = Key::generate().unwrap();
        std::fs::write(d.join("k"), format!("{}\n", good.to_hex())).unwrap();
        let back = Key::from_file(&d.join("k")).unwrap();
        assert_eq!(back.0, good.0);
        assert_eq!(format!("{back:?}"), "Key(32 bytes)");
        std::fs::write(d.join("short"), "abcd").unwrap();
        let e = Key::from_file(&d.join("short")).unwrap_err().to_string();
        assert!(
            e.contains("at least 32") && e.contains("leaseway car-key"),
            "{e}"
        );
        std::fs::write(d.join("junk"), "zz".repeat(32)).unwrap();
        assert!(Key::from_file(&d.join("junk")).is_err());
        assert!(Key::from_file(&d.join("none")).is_err());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
