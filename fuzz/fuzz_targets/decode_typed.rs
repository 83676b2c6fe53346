//! The services' entry point, `decode_with_encoding`, for every message type and both
//! formats: the first byte picks the type and the format (the encoding string a publisher
//! sets, `application/postcard;WheelCmd`); with the top bit set the encoding string itself
//! is fuzzed (up to the first NUL). A decoded message has the announced type.
#![no_main]

use atoc_protocol::{MessageKind, WireFormat, decode_with_encoding};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&select, rest)) = data.split_first() else {
        return;
    };
    if select & 0x80 != 0 {
        let (enc, payload) = match rest.iter().position(|b| *b == 0) {
            Some(i) => (&rest[..i], &rest[i + 1..]),
            None => (rest, &[][..]),
        };
        if let Ok(enc) = std::str::from_utf8(enc) {
            let _ = decode_with_encoding(payload, enc);
        }
        return;
    }
    let kinds = MessageKind::ALL;
    let kind = kinds[usize::from(select >> 1) % kinds.len()];
    let format = if select & 1 == 0 {
        WireFormat::Postcard
    } else {
        WireFormat::Json
    };
    if let Ok(msg) = decode_with_encoding(rest, &format.encoding(Some(kind))) {
        assert_eq!(msg.kind(), kind, "decoded a message of another type than announced");
    }
});
