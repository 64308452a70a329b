//! Helpers shared by the integration tests (each test binary uses some of them).
#![allow(dead_code)]

pub mod lab;

/// Adds a protocol parsed from `text` to `lib`, as a user file named `<name>.toml`.
pub fn with_protocol(lib: &mut orthotact::config::Library, name: &str, text: &str) {
    lib.protocols.push(orthotact::config::Entry {
        name: name.into(),
        origin: orthotact::config::Origin::User(format!("{name}.toml").into()),
        text: text.into(),
        value: <orthotact::protocol::Protocol as orthotact::config::Definition>::parse(name, text).unwrap(),
    });
}
