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

/// MetaEMG at a test's size: 50-sample windows every 25, a 16–8 network, a few epochs.
pub fn tiny_metaemg(scenario: orthotact::experiment::metaemg::Scenario) -> orthotact::experiment::metaemg::Options {
    let mut opts = orthotact::experiment::metaemg::Options::small(scenario);
    opts.model.window = 50;
    opts.model.hidden = [16, 8];
    opts.spec.window = 50;
    opts.spec.stride = 25;
    opts.maml.epochs = 3;
    opts.converged_epochs = 5;
    opts.pretrain_epochs = 3;
    opts
}
