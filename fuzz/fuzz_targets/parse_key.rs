//! Any string through the key parser: an error or a parsed key, never a panic; parsing is a
//! function of the string, `Keys::parse` agrees with it, and a parsed key is rebuilt exactly
//! by `Keys::key`.
#![no_main]

use atoc_protocol::{Keys, parse_key};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(key) = std::str::from_utf8(data) else {
        return;
    };
    let parsed = parse_key(key);
    assert_eq!(parsed, parse_key(key));
    if let Ok(p) = &parsed {
        let keys = Keys::new(p.world.as_str()).expect("a parsed world is a valid id");
        assert_eq!(keys.parse(key).as_ref(), Ok(&p.kind));
        assert_eq!(keys.key(&p.kind), key, "a parsed key is rebuilt as it was");
    }
});
