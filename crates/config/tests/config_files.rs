//! Every `*.toml` in the repository's `config/` directory parses; the ones with daemon
//! sections validate for the daemon (stability limits and bus budget enforced).

use std::path::Path;

use ergo_config::{ConfigSource, Stability};

#[test]
fn every_config_file_parses() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let mut checked = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("config/ exists") {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let src = ConfigSource::load(&path).unwrap_or_else(|e| panic!("{e}"));
        src.model(Stability::Warn).unwrap_or_else(|e| panic!("{e}"));
        if src.raw.loop_.is_some() || src.raw.safety.is_some() || src.raw.hardware.is_some() {
            let d = src.daemon().unwrap_or_else(|e| panic!("{e}"));
            assert!(d.bus_load <= 0.85);
        }
        checked.push(path.file_name().unwrap().to_string_lossy().into_owned());
    }
    checked.sort();
    // The two files the README and the HIL suite rely on must be among them.
    for must in ["demo.toml", "vcan.toml"] {
        assert!(
            checked.iter().any(|c| c == must),
            "{must} missing: {checked:?}"
        );
    }
}
