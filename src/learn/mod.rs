//! Neural models on tch (libtorch). CPU by default, the GPU when one is present.

pub mod mlp;

/// The device models train on: CUDA when available, CPU otherwise.
pub fn default_device() -> tch::Device {
    tch::Device::cuda_if_available()
}
