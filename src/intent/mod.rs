//! The classifiers that infer intents ([`crate::vocab::Intent`]), behind one [`model::IntentModel`] trait.

pub mod events;
pub mod forest;
pub mod input;
pub mod lda;
pub mod live;
pub mod metrics;
pub mod model;
pub mod reactemg;
pub mod semiemg;
pub mod store;
pub mod transformer;
pub mod tsne;

/// Holds libtorch's one global random generator for a seeded piece of work: `manual_seed` and
/// the draws after it must not interleave with another thread's (a test, a background job), or
/// the same seed gives other weights and batches.
pub fn seeded_torch(seed: i64) -> std::sync::MutexGuard<'static, ()> {
    static GENERATOR: std::sync::Mutex<()> = std::sync::Mutex::new(());
    // A panic elsewhere while holding it leaves nothing half-done that matters here.
    let guard = GENERATOR.lock().unwrap_or_else(|e| e.into_inner());
    tch::manual_seed(seed);
    guard
}
