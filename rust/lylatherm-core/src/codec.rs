//! The sealed byte format of snapshots and serialised configurations: a postcard payload with
//! its CRC-32 appended, so that damaged bytes are refused before anything is decoded.
//!
//! A leaf module: it knows bytes and errors, nothing of what the payload holds.

use crate::error::{EngineError, Result};

/// Appends the CRC-32 of `payload` (little-endian), so that damaged bytes are refused.
pub fn seal(mut payload: Vec<u8>) -> Vec<u8> {
    let crc = crc32fast::hash(&payload);
    payload.extend_from_slice(&crc.to_le_bytes());
    payload
}

/// The payload of sealed bytes, or why they are not intact.
pub fn unseal(bytes: &[u8]) -> Result<&[u8]> {
    if bytes.len() < 4 {
        return Err(EngineError::BadSnapshot { reason: format!("{} bytes: too short to be a snapshot", bytes.len()) });
    }
    let (payload, crc) = bytes.split_at(bytes.len() - 4);
    let expected = u32::from_le_bytes(crc.try_into().expect("4 bytes"));
    if crc32fast::hash(payload) != expected {
        return Err(EngineError::BadSnapshot {
            reason: "checksum mismatch: the bytes are damaged or not a snapshot".into(),
        });
    }
    Ok(payload)
}
