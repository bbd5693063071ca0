//! Decoding untrusted payloads into messages, with every failure mapped to
//! a [`ProtoError`] the daemon can send straight back.
//!
//! The size check comes before parsing so an oversize payload costs
//! nothing. Decoding checks syntax, types and the schema version only; the
//! checks that need the brain's dimensions are the messages' `validate`
//! methods, which the daemon calls next.

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::error::{ErrorCode, ProtoError};
use crate::step::StepRequest;
use crate::suggestion::Suggestion;

/// Longest error message taken from serde_json: its messages quote the
/// input (e.g. an unknown variant), and the input is the sender's.
const MAX_MESSAGE: usize = 256;

fn bounded(mut s: String) -> String {
    if s.len() > MAX_MESSAGE {
        let mut end = MAX_MESSAGE;
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        s.truncate(end);
        s.push_str("...");
    }
    s
}

/// Decodes any message, refusing payloads over `max_len` bytes.
///
/// Codes: `too_large` over the limit; `non_finite` for a number too large
/// for an f64 (JSON has no NaN or infinity literals, so `1e999` is the only
/// way one can be sent); `malformed` for everything else, including a
/// wrong `"v"`.
pub fn decode<T: DeserializeOwned>(bytes: &[u8], max_len: usize) -> Result<T, ProtoError> {
    check_len(bytes.len(), max_len)?;
    serde_json::from_slice(bytes).map_err(|e| {
        let msg = bounded(e.to_string());
        // serde_json reports an f64 overflow as "number out of range" (a
        // syntax error), whatever field it is in.
        if msg.starts_with("number out of range") {
            ProtoError::non_finite(msg)
        } else {
            ProtoError::malformed(msg)
        }
    })
}

/// `too_large` for a payload of `len` bytes over `max_len`: what
/// [`decode`] checks first, for a caller that can refuse a payload before
/// copying it out of the transport.
pub fn check_len(len: usize, max_len: usize) -> Result<(), ProtoError> {
    if len > max_len {
        return Err(ProtoError::new(
            ErrorCode::TooLarge,
            format!("payload is {len} bytes; the limit is {max_len}"),
        ));
    }
    Ok(())
}

/// Decodes a step request; see [`decode`] for the codes. Follow with
/// [`StepRequest::validate`].
pub fn decode_step_request(bytes: &[u8], max_len: usize) -> Result<StepRequest, ProtoError> {
    decode(bytes, max_len)
}

/// Decodes a suggestion; see [`decode`] for the codes. Follow with
/// [`Suggestion::validate`].
pub fn decode_suggestion(bytes: &[u8], max_len: usize) -> Result<Suggestion, ProtoError> {
    decode(bytes, max_len)
}

/// Encodes a message as compact JSON.
///
/// serde_json writes a NaN or infinite f64 as `null`, which the other side
/// would then refuse as malformed: the sender must keep non-finite values
/// out of its messages (the learner never produces them).
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, ProtoError> {
    serde_json::to_vec(msg)
        .map_err(|e| ProtoError::new(ErrorCode::Internal, format!("cannot encode: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::limits::DEFAULT_MAX_PAYLOAD_BYTES as MAX;

    const GOOD: &str = r#"{"v":1,"episode":0,"seq":0,"sensors":[0.1,0.2],"reward":null,"done":null,"mode":"learn"}"#;

    fn code(s: &str) -> ErrorCode {
        decode_step_request(s.as_bytes(), MAX).unwrap_err().code
    }

    #[test]
    fn decodes_good() {
        let r = decode_step_request(GOOD.as_bytes(), MAX).unwrap();
        assert_eq!(r.sensors, [0.1, 0.2]);
        assert_eq!(encode(&r).unwrap(), GOOD.as_bytes());
    }

    #[test]
    fn too_large_before_parsing() {
        let e = decode_step_request(GOOD.as_bytes(), GOOD.len() - 1).unwrap_err();
        assert_eq!(e.code, ErrorCode::TooLarge);
        assert!(decode_step_request(GOOD.as_bytes(), GOOD.len()).is_ok());
        // Garbage over the limit is too_large, not malformed.
        let big = vec![b'x'; MAX + 1];
        assert_eq!(
            decode_step_request(&big, MAX).unwrap_err().code,
            ErrorCode::TooLarge
        );
    }

    #[test]
    fn malformed() {
        for s in [
            "",
            "{",
            "null",
            "[]",
            "not json",
            r#"{"v":1}"#,
            r#"{"episode":0,"seq":0,"sensors":[]}"#,
            r#"{"v":2,"episode":0,"seq":0,"sensors":[]}"#,
            r#"{"v":"1","episode":0,"seq":0,"sensors":[]}"#,
            r#"{"v":1,"episode":-1,"seq":0,"sensors":[]}"#,
            r#"{"v":1,"episode":0.5,"seq":0,"sensors":[]}"#,
            r#"{"v":1,"episode":0,"seq":0,"sensors":[null]}"#,
            r#"{"v":1,"episode":0,"seq":0,"sensors":["1"]}"#,
            r#"{"v":1,"episode":0,"seq":0,"sensors":[NaN]}"#,
            r#"{"v":1,"episode":0,"seq":0,"sensors":[Infinity]}"#,
            r#"{"v":1,"episode":0,"seq":0,"sensors":[],"mode":"explore"}"#,
            r#"{"v":1,"episode":0,"seq":0,"sensors":[],"done":true}"#,
            r#"{"v":1,"episode":0,"seq":0,"sensors":[]} trailing"#,
            r#"{"v":1,"episode":18446744073709551616,"seq":0,"sensors":[]}"#,
        ] {
            assert_eq!(code(s), ErrorCode::Malformed, "{s}");
        }
        assert_eq!(
            decode_step_request(&[0xff, 0xfe], MAX).unwrap_err().code,
            ErrorCode::Malformed
        );
    }

    #[test]
    fn version_error_is_clear() {
        let e =
            decode_step_request(br#"{"v":2,"episode":0,"seq":0,"sensors":[]}"#, MAX).unwrap_err();
        assert!(
            e.message.contains("unsupported schema version 2"),
            "{}",
            e.message
        );
        let e = decode_step_request(br#"{"episode":0,"seq":0,"sensors":[]}"#, MAX).unwrap_err();
        assert!(e.message.contains("missing field `v`"), "{}", e.message);
    }

    #[test]
    fn overflowing_numbers_are_non_finite() {
        for s in [
            r#"{"v":1,"episode":0,"seq":0,"sensors":[1e999]}"#,
            r#"{"v":1,"episode":0,"seq":0,"sensors":[-1e999]}"#,
            r#"{"v":1,"episode":0,"seq":1,"sensors":[0],"reward":1e400}"#,
        ] {
            assert_eq!(code(s), ErrorCode::NonFinite, "{s}");
        }
        // Underflow is just zero, which is finite and fine.
        let r =
            decode_step_request(br#"{"v":1,"episode":0,"seq":0,"sensors":[1e-999]}"#, MAX).unwrap();
        assert_eq!(r.sensors, [0.0]);
    }

    /// Shortest-form values that serde_json's default (non float_roundtrip)
    /// parser reads back one ulp off; found by the proptests.
    #[test]
    fn floats_are_exact() {
        for x in [
            -6.596154977713626e240,
            -4.473249523882407e63,
            -2.0885706630257773e304,
        ] {
            let r = StepRequest::next(0, 1, vec![x], x);
            let back = decode_step_request(&encode(&r).unwrap(), MAX).unwrap();
            assert_eq!(back.sensors[0].to_bits(), x.to_bits());
            assert_eq!(back.reward.unwrap().to_bits(), x.to_bits());
        }
    }

    #[test]
    fn messages_are_bounded() {
        let s = format!(
            r#"{{"v":1,"episode":0,"seq":0,"sensors":[],"mode":"{}"}}"#,
            "z".repeat(10_000)
        );
        let e = decode_step_request(s.as_bytes(), MAX).unwrap_err();
        assert_eq!(e.code, ErrorCode::Malformed);
        assert!(e.message.len() <= MAX_MESSAGE + 3);
    }

    #[test]
    fn deep_nesting_does_not_crash() {
        let s = format!(
            r#"{{"v":1,"episode":0,"seq":0,"sensors":{}{}}}"#,
            "[".repeat(5000),
            "]".repeat(5000)
        );
        assert_eq!(code(&s), ErrorCode::Malformed);
    }

    #[test]
    fn suggestion_decoder() {
        let s = decode_suggestion(
            br#"{"v":1,"source":"r2","center":[0,1],"width":0.1,"gain":1,"ttl_steps":3}"#,
            MAX,
        )
        .unwrap();
        s.validate(2, 100).unwrap();
        assert_eq!(
            decode_suggestion(
                br#"{"v":1,"source":"r2","center":[1e999],"width":0.1,"gain":1}"#,
                MAX
            )
            .unwrap_err()
            .code,
            ErrorCode::NonFinite
        );
    }
}
