//! Fuzzes the candump log parser: no panic, and a parsed frame writes back to a line
//! that parses to the same frame.
#![no_main]

use ergo_can_codec::candump;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: &[u8]| {
    let Ok(s) = core::str::from_utf8(input) else {
        return;
    };
    if let Ok(l) = candump::parse_line(s) {
        let mut out = String::new();
        candump::write_line(&mut out, l.timestamp, l.iface, &l.frame).unwrap();
        let again = candump::parse_line(&out).expect("written line parses");
        assert_eq!(again.frame, l.frame);
        assert_eq!(again.timestamp, l.timestamp);
    }
});
