//! Any bytes through the postcard decoder: an error or a valid message, never a panic; a
//! decoded message re-encodes to bytes that decode to the same message.
#![no_main]

use atoc_protocol::{WireFormat, decode, encode};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(msg) = decode(data, WireFormat::Postcard) {
        let again = decode(&encode(&msg, WireFormat::Postcard), WireFormat::Postcard)
            .expect("a decoded message re-encodes to a decodable one");
        assert_eq!(again, msg);
    }
});
