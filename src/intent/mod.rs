//! The classifiers that infer intents ([`crate::vocab::Intent`]), behind one [`model::IntentModel`] trait.

pub mod events;
pub mod forest;
pub mod input;
pub mod lda;
pub mod live;
pub mod metrics;
pub mod model;
pub mod semiemg;
pub mod store;
pub mod transformer;
pub mod tsne;
